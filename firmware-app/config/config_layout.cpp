// The face layout part of facebox.toml: [[marker]], [[group]], [[blendshape]] and [[eye]] into
// a Layout whose indices the pipeline can trust (names unique per kind, every reference
// resolved, influence sized to all markers, at most one eye per side).
#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "pipeline/eye_solver.hpp"
#include "pipeline/limits.hpp"
#include "pipeline/text.hpp"

#include "firmware-app/config/config_reader.hpp"

namespace facebox::config_detail {
namespace {

constexpr int kMaxWindow = 1000;        // px; a window this big is a typo, not a search window
constexpr int kMinEyeWindow = 16;       // px; smaller cannot hold an iris and its sclera
constexpr double kMaxInfluence = 10.0;  // |influence|; "any value" (thesis 4.4), within reason

const char* kNameRule = "may contain only letters, digits, '_', '-' and '.'";

// Names go into CSV headers, OSC addresses and JSON keys: a safe alphabet, and short.
void checkName(const TableReader& r, std::string_view key, const std::string& name) {
    if (name.size() > LayoutLimits::kNameBytes) {
        r.failKey(key, quoted(name.substr(0, 20)) + "... is longer than " +
                           std::to_string(LayoutLimits::kNameBytes) + " bytes");
    }
    if (!isValidName(name)) r.failKey(key, quoted(name) + " " + kNameRule);
}

using NameLines = std::unordered_map<std::string, int>;     // name -> line first defined
using NameIndex = std::unordered_map<std::string, int>;     // name -> index in its list

// [[name]] entries, or an empty list when absent; more than `limit` is an error at the first
// entry too many, before any of them is parsed.
std::vector<const toml::table*> tableArray(const std::string& file, const toml::table& root,
                                           std::string_view name, int limit) {
    std::vector<const toml::table*> tables;
    const toml::node* node = root.get(name);
    if (node == nullptr) return tables;
    const auto* array = node->as_array();
    if (array == nullptr) {
        fail(file, lineOf(*node),
             std::string(name) + ": expected [[" + std::string(name) +
                 "]] (an array of tables), got " + typeName(*node));
    }
    for (const toml::node& element : *array) {
        const auto* table = element.as_table();
        if (table == nullptr) {
            fail(file, lineOf(element),
                 std::string(name) + ": expected a table, got " + typeName(element));
        }
        if (tables.size() == static_cast<std::size_t>(limit)) {
            fail(file, lineOf(element),
                 "too many [[" + std::string(name) + "]] entries (" +
                     std::to_string(array->size()) + "): at most " + std::to_string(limit));
        }
        tables.push_back(table);
    }
    return tables;
}

// How messages name entry `index` of a [[kind]] array: by its name when it has a usable one.
std::string entryContext(const toml::table& table, std::string_view kind, std::size_t index) {
    if (const auto* name = table.get_as<std::string>("name")) {
        if (isValidName(name->get())) return std::string(kind) + " " + quoted(name->get());
    }
    return std::string(kind) + " #" + std::to_string(index + 1);
}

// The entry's name, checked for spelling and uniqueness within its kind.
std::string uniqueName(const TableReader& r, NameLines& seen) {
    std::string name = r.requireText("name");
    checkName(r, "name", name);
    const auto [it, inserted] = seen.emplace(name, r.lineOf("name"));
    if (!inserted) {
        r.failTable("duplicate name, first defined on line " + std::to_string(it->second),
                    r.lineOf("name"));
    }
    return name;
}

// A [a, b] array of two numbers (integers when `integers`).
std::pair<double, double> readPair(const TableReader& r, std::string_view key, bool integers,
                                   const char* shape) {
    const toml::node* node = r.find(key);
    const auto* array = node->as_array();
    if (array == nullptr || array->size() != 2) {
        const std::string got =
            array != nullptr ? "an array of " + std::to_string(array->size()) : typeName(*node);
        r.failKey(key, std::string("expected ") + shape + ", got " + got);
    }
    double values[2];
    for (std::size_t i = 0; i < 2; ++i) {
        const toml::node& element = (*array)[i];
        if (const auto* v = element.as_integer()) {
            values[i] = static_cast<double>(v->get());
        } else if (const auto* f = element.as_floating_point(); f != nullptr && !integers) {
            values[i] = f->get();
            if (!std::isfinite(values[i])) r.failKey(key, "expected finite numbers");
        } else {
            r.failKey(key, std::string("expected ") + shape + ", got " + typeName(element) +
                               " as element " + std::to_string(i + 1));
        }
    }
    return {values[0], values[1]};
}

MarkerDef parseMarker(const TableReader& r, const CameraConfig& camera, NameLines& names,
                      std::vector<std::string>& regions, NameIndex& region_index) {
    r.allowOnly({"name", "color", "at", "window", "region", "rigid"});
    MarkerDef m;
    m.name = uniqueName(r, names);
    const auto color = r.choice<MarkerColor>(
        "color", {{"blue", MarkerColor::Blue}, {"green", MarkerColor::Green}});
    if (!color) r.missing("color");
    m.color = *color;
    if (!r.has("at")) r.missing("at");
    const auto [x, y] = readPair(r, "at", false, "[x, y] in pixels");
    if (x < 0 || y < 0 || x >= camera.width || y >= camera.height) {
        r.failKey("at", "[" + formatNumber(x) + ", " + formatNumber(y) + "] is outside the " +
                            std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                            " camera frame");
    }
    m.at = {static_cast<float>(x), static_cast<float>(y)};
    if (r.has("window")) {
        const auto [w, h] = readPair(r, "window", true, "[width, height] in whole pixels");
        if (w < 1 || h < 1 || w > kMaxWindow || h > kMaxWindow) {
            r.failKey("window", "must be between 1 and " + std::to_string(kMaxWindow) +
                                    " pixels each, got [" + formatNumber(w) + ", " +
                                    formatNumber(h) + "]");
        }
        m.window_w = static_cast<int>(w);
        m.window_h = static_cast<int>(h);
    }
    const std::string region = r.requireText("region");
    checkName(r, "region", region);
    const auto [it, inserted] = region_index.emplace(region, static_cast<int>(regions.size()));
    if (inserted) {
        if (regions.size() == static_cast<std::size_t>(LayoutLimits::kRegions)) {
            r.failKey("region", "too many regions: at most " +
                                    std::to_string(LayoutLimits::kRegions));
        }
        regions.push_back(region);
    }
    m.region = it->second;
    m.rigid = r.boolean("rigid").value_or(false);
    return m;
}

GroupDef parseGroup(const TableReader& r, const std::vector<std::string>& regions,
                    const NameIndex& region_index, NameLines& names) {
    r.allowOnly({"name", "region"});
    GroupDef g;
    g.name = uniqueName(r, names);
    const std::string region = r.requireText("region");
    const auto it = region_index.find(region);
    if (it == region_index.end()) {
        r.failKey("region", "no marker has region " + quoted(region) + didYouMean(region, regions));
    }
    g.region = it->second;
    return g;
}

// influence = { marker = weight, ... }: listed markers get their weight, the others 0.
void parseInfluence(const TableReader& r, const Layout& layout, const NameIndex& marker_index,
                    const GroupDef& group, std::vector<float>& influence) {
    const toml::node* node = r.find("influence");
    const auto* table = node->as_table();
    if (table == nullptr) {
        r.failKey("influence", "expected a table of marker = weight, got " + typeName(*node));
    }
    std::fill(influence.begin(), influence.end(), 0.0F);
    const std::string where = r.context() + " influence: ";
    for (const auto& [key, value] : inFileOrder(*table)) {
        const std::string name(key->str());
        const int line = lineOf(*key);
        const auto found = marker_index.find(name);
        if (found == marker_index.end()) {
            std::vector<std::string> region_markers;
            for (const MarkerDef& m : layout.markers) {
                if (m.region == group.region) region_markers.push_back(m.name);
            }
            fail(r.file(), line,
                 where + "unknown marker " + quoted(name) + didYouMean(name, region_markers));
        }
        const auto it = layout.markers.begin() + found->second;
        if (it->region != group.region) {
            fail(r.file(), line,
                 where + "marker " + quoted(name) + " is in region " +
                     quoted(layout.regions[it->region]) + ", not in region " +
                     quoted(layout.regions[group.region]) + " of group " + quoted(group.name));
        }
        const auto* number = value->as_floating_point();
        const auto* integer = value->as_integer();
        if (number == nullptr && integer == nullptr) {
            fail(r.file(), line, where + name + ": expected a number, got " + typeName(*value));
        }
        const double v = number != nullptr ? number->get() : static_cast<double>(integer->get());
        if (!std::isfinite(v) || std::abs(v) > kMaxInfluence) {
            fail(r.file(), line,
                 where + name + ": must be between -" + formatNumber(kMaxInfluence) + " and " +
                     formatNumber(kMaxInfluence) + ", got " + formatNumber(v));
        }
        influence[it - layout.markers.begin()] = static_cast<float>(v);
    }
    if (std::all_of(influence.begin(), influence.end(), [](float v) { return v == 0.0F; })) {
        r.failKey("influence", "is 0 for every marker: the blendshape could never move");
    }
}

BlendshapeDef parseBlendshape(const TableReader& r, const Layout& layout,
                              const NameIndex& marker_index, const NameIndex& group_index,
                              NameLines& names) {
    r.allowOnly({"name", "group", "influence"});
    BlendshapeDef b;
    b.name = uniqueName(r, names);
    const std::string group = r.requireText("group");
    const auto found = group_index.find(group);
    if (found == group_index.end()) {
        std::vector<std::string> groups;
        for (const GroupDef& g : layout.groups) groups.push_back(g.name);
        r.failKey("group", "unknown group " + quoted(group) + didYouMean(group, groups));
    }
    const auto it = layout.groups.begin() + found->second;
    b.group = found->second;
    b.influence.assign(layout.markers.size(), 0.0F);
    if (r.has("influence")) {
        parseInfluence(r, layout, marker_index, *it, b.influence);
    } else {
        for (std::size_t m = 0; m < layout.markers.size(); ++m) {
            if (layout.markers[m].region == it->region) b.influence[m] = 1.0F;
        }
    }
    return b;
}

// [[eye]]: side, anchors (marker names), offset from their mean and the window's size.
EyeDef parseEye(const TableReader& r, const Layout& layout, const NameIndex& marker_index,
                const CameraConfig& camera) {
    r.allowOnly({"side", "anchors", "offset", "size"});
    EyeDef e;
    const auto side =
        r.choice<EyeSide>("side", {{"left", EyeSide::Left}, {"right", EyeSide::Right}});
    if (!side) r.missing("side");
    e.side = *side;
    if (!r.has("anchors")) r.missing("anchors");
    const toml::node* node = r.find("anchors");
    const auto* array = node->as_array();
    if (array == nullptr || array->empty()) {
        r.failKey("anchors",
                  "expected a non-empty array of marker names, got " +
                      (array != nullptr ? std::string("an empty array") : typeName(*node)));
    }
    std::vector<std::string> names;
    for (const MarkerDef& m : layout.markers) names.push_back(m.name);
    for (std::size_t i = 0; i < array->size(); ++i) {
        const toml::node& element = (*array)[i];
        const auto* name = element.as_string();
        if (name == nullptr) {
            r.failKey("anchors", "expected marker names, got " + typeName(element) +
                                     " as element " + std::to_string(i + 1));
        }
        const auto found = marker_index.find(name->get());
        if (found == marker_index.end()) {
            r.failKey("anchors",
                      "unknown marker " + quoted(name->get()) + didYouMean(name->get(), names));
        }
        if (std::find(e.anchors.begin(), e.anchors.end(), found->second) != e.anchors.end()) {
            r.failKey("anchors", "marker " + quoted(name->get()) + " is listed twice");
        }
        e.anchors.push_back(found->second);
    }
    if (r.has("offset")) {
        const auto [dx, dy] = readPair(r, "offset", false, "[dx, dy] in pixels");
        if (std::abs(dx) > camera.width || std::abs(dy) > camera.height) {
            r.failKey("offset", "[" + formatNumber(dx) + ", " + formatNumber(dy) +
                                    "] is larger than the " + std::to_string(camera.width) + "x" +
                                    std::to_string(camera.height) + " camera frame");
        }
        e.offset = {static_cast<float>(dx), static_cast<float>(dy)};
    }
    if (r.has("size")) {
        const auto [w, h] = readPair(r, "size", true, "[width, height] in whole pixels");
        if (w < kMinEyeWindow || h < kMinEyeWindow || w > kMaxWindow || h > kMaxWindow) {
            r.failKey("size", "must be between " + std::to_string(kMinEyeWindow) + " and " +
                                  std::to_string(kMaxWindow) + " pixels each, got [" +
                                  formatNumber(w) + ", " + formatNumber(h) + "]");
        }
        e.window_w = static_cast<int>(w);
        e.window_h = static_cast<int>(h);
    }
    return e;
}

}  // namespace

Layout parseLayout(const std::string& file, const toml::table& root, const CameraConfig& camera) {
    Layout layout;
    NameLines marker_names, group_names, blendshape_names;
    NameIndex region_index, marker_index, group_index;
    // All three counts are checked before any entry is parsed: a huge file fails at once.
    const auto markers = tableArray(file, root, "marker", LayoutLimits::kMarkers);
    const auto groups = tableArray(file, root, "group", LayoutLimits::kGroups);
    const auto blendshapes = tableArray(file, root, "blendshape", LayoutLimits::kBlendshapes);
    const auto eyes = tableArray(file, root, "eye", 2);
    for (std::size_t i = 0; i < markers.size(); ++i) {
        const TableReader r(file, *markers[i], entryContext(*markers[i], "marker", i));
        layout.markers.push_back(
            parseMarker(r, camera, marker_names, layout.regions, region_index));
        marker_index.emplace(layout.markers.back().name, static_cast<int>(i));
    }
    if (layout.markers.empty()) fail(file, 1, "no [[marker]] defined: a layout needs markers");
    for (std::size_t i = 0; i < groups.size(); ++i) {
        const TableReader r(file, *groups[i], entryContext(*groups[i], "group", i));
        layout.groups.push_back(parseGroup(r, layout.regions, region_index, group_names));
        group_index.emplace(layout.groups.back().name, static_cast<int>(i));
    }
    std::vector<bool> used(layout.groups.size(), false);
    for (std::size_t i = 0; i < blendshapes.size(); ++i) {
        const TableReader r(file, *blendshapes[i], entryContext(*blendshapes[i], "blendshape", i));
        layout.blendshapes.push_back(
            parseBlendshape(r, layout, marker_index, group_index, blendshape_names));
        used[static_cast<std::size_t>(layout.blendshapes.back().group)] = true;
    }
    // A group without a blendshape would make the actor perform a pose that moves nothing.
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        if (!used[g]) {
            fail(file, lineOf(*groups[g]),
                 "group " + quoted(layout.groups[g].name) +
                     ": has no blendshape (add a "
                     "[[blendshape]] with group = " +
                     quoted(layout.groups[g].name) + ")");
        }
    }
    int side_line[2] = {0, 0};
    for (std::size_t i = 0; i < eyes.size(); ++i) {
        const auto* side = eyes[i]->get_as<std::string>("side");
        const bool named = side != nullptr && (side->get() == "left" || side->get() == "right");
        const TableReader r(file, *eyes[i],
                            named ? "eye " + quoted(side->get()) : "eye #" + std::to_string(i + 1));
        layout.eyes.push_back(parseEye(r, layout, marker_index, camera));
        int& first = side_line[static_cast<int>(layout.eyes.back().side)];
        if (first != 0) {
            r.failKey("side",
                      "a second " +
                          std::string(layout.eyes.back().side == EyeSide::Left ? "left" : "right") +
                          " eye, the first is on line " + std::to_string(first));
        }
        first = r.lineOf("side");
    }
    // An eye sends its own seven channels (pipeline/eye_solver.hpp): a blendshape of the same
    // name would be sent twice with two values.
    for (std::size_t j = 0; j < layout.blendshapes.size(); ++j) {
        for (const EyeDef& e : layout.eyes) {
            for (int c = 0; c < kEyeChannelsPerEye; ++c) {
                if (layout.blendshapes[j].name != eyeChannelName(e.side, c)) continue;
                fail(file, lineOf(*blendshapes[j]),
                     "blendshape " + quoted(layout.blendshapes[j].name) +
                         ": the " + eyeSideName(e.side) +
                         " [[eye]] measures this channel itself; rename the blendshape or "
                         "remove the [[eye]]");
            }
        }
    }
    return layout;
}

}  // namespace facebox::config_detail
