// Shared pieces of `facebox synth` (synth_cli.hpp).
#include "firmware-app/cli/synth_cli.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

namespace facebox::synth_cli {

double parseNumber(const std::string& text, const char* option, double min, double max) {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || errno != 0 || !std::isfinite(v) ||
        v < min || v > max) {
        throw Error(std::string(option) + ": expected a number from " + std::to_string(min) +
                    " to " + std::to_string(max) + ", got '" + text + "'");
    }
    return v;
}

// Numbers are taken as text and parsed here so a bad value is a one-line facebox::Error
// (exit 1) naming the option, like every other bad input.
long long parseWhole(const std::string& text, const char* option, long long min, long long max) {
    long long v = 0;
    const char* end = text.data() + text.size();
    const auto r = std::from_chars(text.data(), end, v);
    if (text.empty() || r.ec != std::errc() || r.ptr != end || v < min || v > max) {
        throw Error(std::string(option) + ": expected a whole number from " + std::to_string(min) +
                    " to " + std::to_string(max) + ", got '" + text + "'");
    }
    return v;
}

std::uint64_t parseSeed(const std::string& text) {
    std::uint64_t v = 0;
    const char* end = text.data() + text.size();
    const auto r = std::from_chars(text.data(), end, v);
    if (text.empty() || r.ec != std::errc() || r.ptr != end) {
        throw Error("--seed: expected a non-negative whole number, got '" + text + "'");
    }
    return v;
}

double parseSigma(const std::string& text) {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || errno != 0 || !std::isfinite(v) ||
        v < 0.0 || v > 64.0) {
        throw Error("--noise: expected a noise sigma from 0 to 64 (8-bit levels), got '" + text +
                    "'");
    }
    return v;
}

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    if (!in) throw Error(path + ": cannot read");
    return s.str();
}

// True if a (left-trimmed) TOML line assigns `key`: key, optional blanks, '='.
bool assigns(std::string_view line, std::string_view key) {
    if (line.substr(0, key.size()) != key) return false;
    const auto next = line.find_first_not_of(" \t", key.size());
    return next != std::string_view::npos && line[next] == '=';
}

// The config text with [camera] source replaced (or added), other lines untouched.
std::string withCameraSource(const std::string& text, const std::string& source) {
    const std::string line = "source = \"" + source +
                             "\"  # written by facebox synth; relative "
                             "paths are relative to the directory facebox runs in";
    std::istringstream in(text);
    std::string out;
    std::string l;
    bool in_camera = false;
    bool done = false;
    while (std::getline(in, l)) {
        const auto first = l.find_first_not_of(" \t");
        const std::string_view trimmed =
            first == std::string::npos ? std::string_view() : std::string_view(l).substr(first);
        if (!trimmed.empty() && trimmed.front() == '[') {
            if (in_camera && !done) {  // [camera] had no source line: add one at its end
                out += line + "\n";
                done = true;
            }
            in_camera = trimmed.rfind("[camera]", 0) == 0;
        } else if (in_camera && !done && assigns(trimmed, "source")) {
            out += line + "\n";
            done = true;
            continue;
        }
        out += l + "\n";
    }
    if (!done) out += (in_camera ? "" : "\n[camera]\n") + line + "\n";
    return out;
}

void writeFile(const fs::path& path, const std::string& text) {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << text;
    f.close();
    if (!f) throw Error(path.string() + ": cannot write: " + std::strerror(errno));
}

std::FILE* openOut(const fs::path& path) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (f == nullptr) throw Error(path.string() + ": cannot write: " + std::strerror(errno));
    return f;
}

void writeHeaders(const Layout& layout, Outputs& o) {
    std::fputs("frame,time_s", o.weights);
    for (const BlendshapeDef& b : layout.blendshapes)
        std::fprintf(o.weights, ",%s", b.name.c_str());
    std::fputs("\n", o.weights);
    std::fputs("frame,time_s", o.markers);
    for (const MarkerDef& m : layout.markers) {
        std::fprintf(o.markers, ",%s_x,%s_y", m.name.c_str(), m.name.c_str());
    }
    std::fputs("\n", o.markers);
}

void prepareDir(const fs::path& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir)) {
        throw Error("--out " + dir.string() + ": cannot create directory: " +
                    (ec ? ec.message() : "a file of that name exists"));
    }
}

}  // namespace facebox::synth_cli
