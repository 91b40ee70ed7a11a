// Untrusted text in error messages: quote() puts it in double quotes with control characters,
// quotes and backslashes escaped (\n, \t, \x1b...) and very long text cut, so a name holding a
// newline or an escape sequence cannot split a `file:line: message` or rewrite a terminal.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace facebox {

inline std::string quote(std::string_view text, std::size_t max_bytes = 100) {
    static constexpr char kHex[] = "0123456789abcdef";
    std::string out = "\"";
    for (std::size_t i = 0; i < text.size(); ++i) {
        if (i == max_bytes) {
            out += "...";
            break;
        }
        const auto c = static_cast<unsigned char>(text[i]);
        switch (c) {
            case '"': out += "\\\""; break;
            case '\\': out += "\\\\"; break;
            case '\n': out += "\\n"; break;
            case '\r': out += "\\r"; break;
            case '\t': out += "\\t"; break;
            default:
                if (c < 0x20 || c == 0x7f) {
                    out += "\\x";
                    out += kHex[c >> 4];
                    out += kHex[c & 15];
                } else {
                    out += static_cast<char>(c);
                }
        }
    }
    return out + "\"";
}

// True when `text` holds a control character (C0, DEL), which no name may.
inline bool hasControlCharacter(std::string_view text) {
    for (const char ch : text) {
        const auto c = static_cast<unsigned char>(ch);
        if (c < 0x20 || c == 0x7f) return true;
    }
    return false;
}

}  // namespace facebox
