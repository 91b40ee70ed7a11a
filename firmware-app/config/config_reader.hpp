// Internal to config*.cpp: typed, line-aware access to one TOML table, so
// every check raises `FILE:LINE: <context> <key>: <problem>` the same way. Not a public API.
#pragma once

#include <toml++/toml.h>

#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "firmware-app/config/config.hpp"

namespace facebox::config_detail {

[[noreturn]] void fail(const std::string& file, int line, const std::string& message);
int lineOf(const toml::node& node);
int lineOf(const toml::key& key);
// TOML type names as a user reads them: string, integer, float, boolean, array, table, ...
std::string typeName(const toml::node& node);
std::string quoted(std::string_view text);
std::string formatNumber(double value);
// The candidate nearest to `word` by edit distance, if it is a plausible typo; else "".
std::string closest(std::string_view word, const std::vector<std::string>& candidates);
// " (did you mean "x"?)" or "".
std::string didYouMean(std::string_view word, const std::vector<std::string>& candidates);
// A table's entries in file order (toml++ iterates in key order; messages and V4L2 controls
// must follow the file).
std::vector<std::pair<const toml::key*, const toml::node*>> inFileOrder(const toml::table& t);
// Names of markers, groups, blendshapes and regions: [A-Za-z0-9_.-]+, so they are safe in
// CSV headers, OSC addresses and JSON keys without quoting.
bool isValidName(std::string_view name);

class TableReader {
  public:
    // `context` is how messages name the table: `[tracking]`, `marker "brow_l_1"`.
    TableReader(const std::string& file, const toml::table& table, std::string context);

    // Rejects the first key (in file order) that is not in `allowed`.
    void allowOnly(std::initializer_list<std::string_view> allowed) const;

    [[nodiscard]] const toml::node* find(std::string_view key) const;
    [[nodiscard]] bool has(std::string_view key) const { return find(key) != nullptr; }
    // Line of the key's value, or of the table header when the key is absent.
    [[nodiscard]] int lineOf(std::string_view key) const;
    [[nodiscard]] int line() const { return config_detail::lineOf(table_); }
    [[nodiscard]] const std::string& file() const { return file_; }
    [[nodiscard]] const std::string& context() const { return context_; }
    [[nodiscard]] const toml::table& table() const { return table_; }

    // Typed getters: std::nullopt when the key is absent; a wrong type is an error.
    [[nodiscard]] std::optional<std::string> string(std::string_view key) const;
    [[nodiscard]] std::optional<std::int64_t> integer(std::string_view key) const;
    [[nodiscard]] std::optional<double> number(std::string_view key) const;  // int or float
    [[nodiscard]] std::optional<bool> boolean(std::string_view key) const;

    // Range-checked getters (inclusive bounds; `low_open` makes the lower one exclusive).
    [[nodiscard]] std::optional<int> intIn(std::string_view key, int low, int high) const;
    [[nodiscard]] std::optional<double> numberIn(std::string_view key, double low, double high,
                                                 bool low_open = false) const;
    // A non-empty string.
    [[nodiscard]] std::optional<std::string> text(std::string_view key) const;
    [[nodiscard]] std::string requireText(std::string_view key) const;
    // One of a fixed set of strings.
    template <typename E>
    [[nodiscard]] std::optional<E> choice(
        std::string_view key, std::initializer_list<std::pair<std::string_view, E>> options) const;

    [[noreturn]] void missing(std::string_view key) const;
    // "<context> <key>: <problem>" at the key's line.
    [[noreturn]] void failKey(std::string_view key, const std::string& problem) const;
    // "<context>: <problem>" at the given line (default: the table's).
    [[noreturn]] void failTable(const std::string& problem, int line = 0) const;

  private:
    [[noreturn]] void failChoice(std::string_view key, const std::string& got,
                                 const std::vector<std::string>& names) const;

    const std::string& file_;
    const toml::table& table_;
    std::string context_;
};

template <typename E>
std::optional<E> TableReader::choice(
    std::string_view key, std::initializer_list<std::pair<std::string_view, E>> options) const {
    const auto value = string(key);
    if (!value) return std::nullopt;
    std::vector<std::string> names;
    for (const auto& [name, option] : options) {
        if (name == *value) return option;
        names.emplace_back(name);
    }
    failChoice(key, *value, names);
}

// `host:port` (host non-empty, may be a bracketed IPv6 address; port 1..65535, or 0 too when
// `allow_any_port`: a listening address where 0 means "any free port").
bool isHostPort(std::string_view text, bool allow_any_port = false);

// Per-table parsers shared between config.cpp and config_layout.cpp.
Layout parseLayout(const std::string& file, const toml::table& root, const CameraConfig& camera);

}  // namespace facebox::config_detail
