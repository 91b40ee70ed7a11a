// TableReader and the helpers behind every config error message (config_reader.hpp).
#include "firmware-app/config/config_reader.hpp"
#include "firmware-app/config/host_port.hpp"
#include "pipeline/text.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace facebox::config_detail {

void fail(const std::string& file, int line, const std::string& message) {
    throw ConfigError(file + ":" + std::to_string(std::max(line, 1)) + ": " + message);
}

int lineOf(const toml::node& node) {
    return static_cast<int>(node.source().begin.line);
}
int lineOf(const toml::key& key) {
    return static_cast<int>(key.source().begin.line);
}

std::string typeName(const toml::node& node) {
    switch (node.type()) {
        case toml::node_type::string:
            return "string";
        case toml::node_type::integer:
            return "integer";
        case toml::node_type::floating_point:
            return "float";
        case toml::node_type::boolean:
            return "boolean";
        case toml::node_type::array:
            return "array";
        case toml::node_type::table:
            return "table";
        case toml::node_type::date:
            return "date";
        case toml::node_type::time:
            return "time";
        case toml::node_type::date_time:
            return "date-time";
        default:
            return "nothing";
    }
}

std::string quoted(std::string_view text) {
    return quote(text);
}

std::string formatNumber(double value) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", value);
    return buf;
}

namespace {

// Levenshtein distance with adjacent transpositions counting 1 ("widht" -> "width").
std::size_t editDistance(std::string_view a, std::string_view b) {
    std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
    for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
    for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
            d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
            if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
                d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
            }
        }
    }
    return d[a.size()][b.size()];
}

}  // namespace

std::vector<std::pair<const toml::key*, const toml::node*>> inFileOrder(const toml::table& t) {
    std::vector<std::pair<const toml::key*, const toml::node*>> entries;
    for (auto&& [key, node] : t) entries.emplace_back(&key, &node);
    std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) {
        const auto& sa = a.first->source().begin;
        const auto& sb = b.first->source().begin;
        return sa.line != sb.line ? sa.line < sb.line : sa.column < sb.column;
    });
    return entries;
}

std::string closest(std::string_view word, const std::vector<std::string>& candidates) {
    // Suggestions are for typos in short names: a long word, or a list too long to scan
    // pairwise, gets none rather than costing seconds.
    if (word.size() > 64 || candidates.size() > 4096) return "";
    // About one typo per three letters; short words must be nearly right to be suggested.
    const std::size_t limit = std::max<std::size_t>(1, word.size() / 3);
    std::string best;
    std::size_t best_distance = limit + 1;
    for (const auto& candidate : candidates) {
        const std::size_t gap = candidate.size() > word.size() ? candidate.size() - word.size()
                                                               : word.size() - candidate.size();
        if (gap >= best_distance) continue;  // the distance is at least the length difference
        const std::size_t d = editDistance(word, candidate);
        if (d < best_distance) {
            best_distance = d;
            best = candidate;
        }
    }
    return best;
}

std::string didYouMean(std::string_view word, const std::vector<std::string>& candidates) {
    const std::string best = closest(word, candidates);
    return best.empty() ? "" : " (did you mean " + quoted(best) + "?)";
}

bool isValidName(std::string_view name) {
    return !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
        return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
               c == '_' || c == '-' || c == '.';
    });
}

bool isHostPort(std::string_view text, bool allow_any_port) {
    // The config insists on an explicit port; the parsing itself is the network's too.
    std::string error;
    return parseHostPort(text, HostPortRules{std::nullopt, allow_any_port}, error).has_value();
}

TableReader::TableReader(const std::string& file, const toml::table& table, std::string context)
    : file_(file), table_(table), context_(std::move(context)) {}

void TableReader::allowOnly(std::initializer_list<std::string_view> allowed) const {
    for (const auto& [key, node] : inFileOrder(table_)) {
        if (std::find(allowed.begin(), allowed.end(), key->str()) != allowed.end()) continue;
        const std::vector<std::string> names(allowed.begin(), allowed.end());
        const std::string problem =
            "unknown key " + quoted(key->str()) + didYouMean(key->str(), names);
        fail(file_, config_detail::lineOf(*key),
             context_.empty() ? problem : context_ + ": " + problem);
    }
}

const toml::node* TableReader::find(std::string_view key) const {
    return table_.get(key);
}

int TableReader::lineOf(std::string_view key) const {
    const toml::node* node = find(key);
    return node != nullptr ? config_detail::lineOf(*node) : line();
}

void TableReader::missing(std::string_view key) const {
    failTable("missing key " + quoted(key));
}

void TableReader::failKey(std::string_view key, const std::string& problem) const {
    const std::string where =
        context_.empty() ? std::string(key) : context_ + " " + std::string(key);
    fail(file_, lineOf(key), where + ": " + problem);
}

void TableReader::failTable(const std::string& problem, int line) const {
    fail(file_, line > 0 ? line : this->line(),
         context_.empty() ? problem : context_ + ": " + problem);
}

void TableReader::failChoice(std::string_view key, const std::string& got,
                             const std::vector<std::string>& names) const {
    std::string expected;
    for (std::size_t i = 0; i < names.size(); ++i) {
        if (i > 0) expected += i + 1 == names.size() ? " or " : ", ";
        expected += quoted(names[i]);
    }
    failKey(key, "expected " + expected + ", got " + quoted(got) + didYouMean(got, names));
}

std::optional<std::string> TableReader::string(std::string_view key) const {
    const toml::node* node = find(key);
    if (node == nullptr) return std::nullopt;
    if (const auto* s = node->as_string()) return s->get();
    failKey(key, "expected a string, got " + typeName(*node));
}

std::optional<std::int64_t> TableReader::integer(std::string_view key) const {
    const toml::node* node = find(key);
    if (node == nullptr) return std::nullopt;
    if (const auto* i = node->as_integer()) return i->get();
    failKey(key, "expected an integer, got " + typeName(*node));
}

std::optional<double> TableReader::number(std::string_view key) const {
    const toml::node* node = find(key);
    if (node == nullptr) return std::nullopt;
    if (const auto* i = node->as_integer()) return static_cast<double>(i->get());
    if (const auto* f = node->as_floating_point()) {
        if (!std::isfinite(f->get())) failKey(key, "expected a finite number");
        return f->get();
    }
    failKey(key, "expected a number, got " + typeName(*node));
}

std::optional<bool> TableReader::boolean(std::string_view key) const {
    const toml::node* node = find(key);
    if (node == nullptr) return std::nullopt;
    if (const auto* b = node->as_boolean()) return b->get();
    failKey(key, "expected a boolean (true or false), got " + typeName(*node));
}

std::optional<int> TableReader::intIn(std::string_view key, int low, int high) const {
    const auto value = integer(key);
    if (!value) return std::nullopt;
    if (*value < low || *value > high) {
        failKey(key, "must be between " + std::to_string(low) + " and " + std::to_string(high) +
                         ", got " + std::to_string(*value));
    }
    return static_cast<int>(*value);
}

std::optional<double> TableReader::numberIn(std::string_view key, double low, double high,
                                            bool low_open) const {
    const auto value = number(key);
    if (!value) return std::nullopt;
    if (low_open ? *value <= low : *value < low) {
        failKey(key, "must be " + std::string(low_open ? "greater than " : "at least ") +
                         formatNumber(low) + ", got " + formatNumber(*value));
    }
    if (*value > high) {
        failKey(key, "must be at most " + formatNumber(high) + ", got " + formatNumber(*value));
    }
    return value;
}

std::optional<std::string> TableReader::text(std::string_view key) const {
    auto value = string(key);
    if (value && value->empty()) failKey(key, "must not be empty");
    return value;
}

std::string TableReader::requireText(std::string_view key) const {
    auto value = text(key);
    if (!value) missing(key);
    return *value;
}

}  // namespace facebox::config_detail
