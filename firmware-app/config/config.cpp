// facebox.toml -> Config: parse with toml++, then the scalar tables ([camera], [tracking],
// [http], [[output]], ...) and the check-config summary. The face layout ([[marker]],
// [[group]], [[blendshape]]) is in config_layout.cpp, the line-aware reader in
// config_reader.cpp. Checks stop at the first error, in table order, so one mistake never
// cascades into a list of follow-on errors.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "firmware-app/config/config.hpp"
#include "firmware-app/config/config_reader.hpp"
#include "hal/camera_source.hpp"
#include "pipeline/timecode.hpp"

namespace facebox {

namespace {

using config_detail::fail;
using config_detail::quoted;
using config_detail::TableReader;

// A top-level [name] table, or nullptr when absent.
const toml::table* sectionTable(const std::string& file, const toml::table& root,
                                std::string_view name) {
    const toml::node* node = root.get(name);
    if (node == nullptr) return nullptr;
    if (const auto* table = node->as_table()) return table;
    fail(file, config_detail::lineOf(*node),
         std::string(name) + ": expected a table ([" + std::string(name) + "]), got " +
             config_detail::typeName(*node));
}

template <typename Fn>
void withSection(const std::string& file, const toml::table& root, std::string_view name, Fn&& fn) {
    if (const toml::table* table = sectionTable(file, root, name)) {
        fn(TableReader(file, *table, "[" + std::string(name) + "]"));
    }
}

void parseControls(const std::string& file, const toml::table& table, CameraConfig& camera) {
    camera.controls_line = config_detail::lineOf(table);
    // File order: some controls (exposure_time_absolute) only take after their auto_* switch.
    for (const auto& [key, node] : config_detail::inFileOrder(table)) {
        std::int64_t value = 0;
        if (const auto* i = node->as_integer()) {
            value = i->get();
        } else if (const auto* b = node->as_boolean()) {
            value = b->get() ? 1 : 0;
        } else {
            fail(file, config_detail::lineOf(*key),
                 "[camera.controls] " + std::string(key->str()) +
                     ": expected an integer or boolean, got " + config_detail::typeName(*node));
        }
        camera.controls.emplace_back(std::string(key->str()), value);
    }
}

// [camera.lens]: OpenCV's pinhole (k1, k2, p1, p2, k3) or fisheye (k1..k4) model, as
// `facebox lens` prints it. After width and height: the principal point must be in the frame.
LensConfig parseLens(const TableReader& r, const CameraConfig& camera) {
    LensConfig lens;
    if (auto m = r.choice<LensConfig::Model>(
            "model", {{"pinhole", LensConfig::Model::Pinhole},
                      {"fisheye", LensConfig::Model::Fisheye}})) {
        lens.model = *m;
    }
    const bool fisheye = lens.model == LensConfig::Model::Fisheye;
    if (fisheye) {
        for (const char* key : {"p1", "p2"}) {
            if (r.has(key)) {
                r.failKey(key, "the fisheye model has no tangential distortion (it takes k1, "
                               "k2, k3, k4)");
            }
        }
        r.allowOnly({"model", "fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"});
    } else {
        if (r.has("k4")) {
            r.failKey("k4", "the pinhole model takes k1, k2, p1, p2, k3 (k4 is the fisheye "
                            "model's: model = \"fisheye\")");
        }
        r.allowOnly({"model", "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"});
    }
    auto need = [&](const char* key) {
        if (!r.has(key)) r.missing(key);
    };
    for (const char* key : {"fx", "fy", "cx", "cy"}) need(key);
    lens.fx = *r.numberIn("fx", 0.0, 1e6, true);
    lens.fy = *r.numberIn("fy", 0.0, 1e6, true);
    // A lens measured at another resolution has its centre elsewhere: caught here.
    lens.cx = *r.numberIn("cx", 0.0, static_cast<double>(camera.width - 1));
    lens.cy = *r.numberIn("cy", 0.0, static_cast<double>(camera.height - 1));
    auto coefficient = [&](const char* key, double& value) {
        if (auto v = r.number(key)) value = *v;  // any finite number (number() checks)
    };
    coefficient("k1", lens.k1);
    coefficient("k2", lens.k2);
    coefficient("k3", lens.k3);
    if (fisheye) {
        coefficient("k4", lens.k4);
    } else {
        coefficient("p1", lens.p1);
        coefficient("p2", lens.p2);
    }
    return lens;
}

void parseCamera(const TableReader& r, CameraConfig& camera) {
    r.allowOnly({"source", "width", "height", "fps", "pixel_format", "controls", "lens"});
    if (auto v = r.text("source")) {
        std::string error;
        const auto source = CameraSource::parse(*v, error);
        if (!source) r.failKey("source", error);
        camera.source = source->spec;
    }
    if (auto v = r.intIn("width", 1, 8192)) camera.width = *v;
    if (camera.width % 2 != 0) {
        r.failKey("width", "must be even (YUYV packs two pixels per sample), got " +
                               std::to_string(camera.width));
    }
    if (auto v = r.intIn("height", 1, 8192)) camera.height = *v;
    if (auto v = r.numberIn("fps", 0.0, 1000.0, true)) camera.fps = *v;
    if (auto v = r.choice<std::string>("pixel_format", {{"YUYV", "YUYV"}, {"MJPG", "MJPG"}})) {
        camera.pixel_format = *v;
    }
    if (const toml::node* node = r.find("controls")) {
        const auto* table = node->as_table();
        if (table == nullptr) {
            r.failKey("controls", "expected a table ([camera.controls]), got " +
                                      config_detail::typeName(*node));
        }
        parseControls(r.file(), *table, camera);
    }
    if (const toml::node* node = r.find("lens")) {
        const auto* table = node->as_table();
        if (table == nullptr) {
            r.failKey("lens", "expected a table ([camera.lens]), got " +
                                  config_detail::typeName(*node));
        }
        camera.lens = parseLens(TableReader(r.file(), *table, "[camera.lens]"), camera);
    }
}

void parseTracking(const TableReader& r, TrackingParams& t) {
    r.allowOnly({"threshold_low", "threshold_high", "key", "key_reference_luma", "prediction",
                 "min_mass", "iterations", "reacquire_scale", "adaptive_windows"});
    // Chroma distances 2B-R-G and 2G-R-B span [-2, 2].
    if (auto v = r.numberIn("threshold_low", -2.0, 2.0)) t.threshold_low = static_cast<float>(*v);
    if (auto v = r.numberIn("threshold_high", -2.0, 2.0)) {
        t.threshold_high = static_cast<float>(*v);
    }
    if (t.threshold_low >= t.threshold_high) {
        const char* key = r.has("threshold_high") ? "threshold_high" : "threshold_low";
        r.failKey(key, "threshold_low (" + config_detail::formatNumber(t.threshold_low) +
                           ") must be below threshold_high (" +
                           config_detail::formatNumber(t.threshold_high) + ")");
    }
    if (auto v = r.choice<KeyMode>("key", {{"chroma", KeyMode::Chroma},
                                           {"window-luma", KeyMode::WindowLuma}})) {
        t.key = *v;
    }
    if (auto v = r.numberIn("key_reference_luma", 0.05, 1.0)) {
        t.key_reference_luma = static_cast<float>(*v);
    }
    if (auto v = r.choice<Prediction>("prediction", {{"none", Prediction::None},
                                                     {"velocity", Prediction::Velocity},
                                                     {"acceleration", Prediction::Acceleration}})) {
        t.prediction = *v;
    }
    if (auto v = r.numberIn("min_mass", 0.0, 1e6)) t.min_mass = static_cast<float>(*v);
    if (auto v = r.intIn("iterations", 1, 10)) t.iterations = *v;
    if (auto v = r.numberIn("reacquire_scale", 1.0, 20.0)) {
        t.reacquire_scale = static_cast<float>(*v);
    }
    if (auto v = r.boolean("adaptive_windows")) t.adaptive_windows = *v;
}

void parseSmoothing(const TableReader& r, SmoothingParams& s) {
    r.allowOnly({"filter", "samples", "min_cutoff_hz", "beta", "d_cutoff_hz"});
    if (auto v =
            r.choice<SmoothingFilter>("filter", {{"none", SmoothingFilter::None},
                                                 {"moving_average", SmoothingFilter::MovingAverage},
                                                 {"one_euro", SmoothingFilter::OneEuro}})) {
        s.filter = *v;
    }
    if (auto v = r.intIn("samples", 1, 240)) s.samples = *v;
    if (auto v = r.numberIn("min_cutoff_hz", 0.0, 1000.0, true)) s.min_cutoff_hz = *v;
    if (auto v = r.numberIn("beta", 0.0, 100.0)) s.beta = *v;
    if (auto v = r.numberIn("d_cutoff_hz", 0.0, 1000.0, true)) s.d_cutoff_hz = *v;
}

// [eyes]: how eye measurements become channels (pipeline/eye_solver.hpp); each [[eye]] is
// the layout's.
void parseEyes(const TableReader& r, EyeParams& e) {
    r.allowOnly({"look_side_deg", "look_up_deg", "look_down_deg", "look_full_deg", "smoothing",
                 "min_cutoff_hz", "beta", "d_cutoff_hz"});
    if (auto v = r.numberIn("look_side_deg", 5.0, 60.0)) e.look_side_deg = static_cast<float>(*v);
    if (auto v = r.numberIn("look_up_deg", 5.0, 60.0)) e.look_up_deg = static_cast<float>(*v);
    if (auto v = r.numberIn("look_down_deg", 5.0, 60.0)) e.look_down_deg = static_cast<float>(*v);
    if (auto v = r.numberIn("look_full_deg", 5.0, 90.0)) e.look_full_deg = static_cast<float>(*v);
    if (auto v = r.choice<bool>("smoothing", {{"none", false}, {"one_euro", true}})) {
        e.smoothing = *v;
    }
    if (auto v = r.numberIn("min_cutoff_hz", 0.0, 1000.0, true)) e.min_cutoff_hz = *v;
    if (auto v = r.numberIn("beta", 0.0, 100.0)) e.beta = *v;
    if (auto v = r.numberIn("d_cutoff_hz", 0.0, 1000.0, true)) e.d_cutoff_hz = *v;
}

void parseSolver(const TableReader& r, SolverParams& s) {
    r.allowOnly({"regularization"});
    if (auto v = r.numberIn("regularization", 0.0, 1.0)) s.regularization = *v;
}

void parseCalibration(const TableReader& r, CalibrationConfig& c) {
    r.allowOnly({"capture_frames", "profile_dir"});
    if (auto v = r.intIn("capture_frames", 1, 10000)) c.capture_frames = *v;
    if (auto v = r.text("profile_dir")) c.profile_dir = *v;
}

void parseHttp(const TableReader& r, HttpConfig& h) {
    r.allowOnly({"listen", "token", "preview_fps", "preview_width", "max_clients",
                 "max_clients_per_address"});
    if (auto v = r.string("listen")) {
        if (!config_detail::isHostPort(*v, true)) {
            r.failKey("listen", "expected host:port (e.g. \"0.0.0.0:8080\"), got " + quoted(*v));
        }
        h.listen = *v;
    }
    if (auto v = r.string("token")) {
        // It travels in an HTTP header: no whitespace or control characters.
        if (std::any_of(v->begin(), v->end(),
                        [](unsigned char c) { return c <= ' ' || c == 127; })) {
            r.failKey("token", "must not contain spaces or control characters");
        }
        h.token = *v;
    }
    if (auto v = r.intIn("preview_fps", 1, 60)) h.preview_fps = *v;
    if (auto v = r.intIn("preview_width", 16, 8192)) h.preview_width = *v;
    if (auto v = r.intIn("max_clients", 4, 65536)) h.max_clients = *v;
    if (auto v = r.intIn("max_clients_per_address", 1, 65536)) h.max_clients_per_address = *v;
}

void parseGpio(const TableReader& r, GpioConfig& g) {
    r.allowOnly(
        {"chip", "rest_line", "pose_line", "record_line", "led_line", "active_low", "debounce_ms"});
    if (auto v = r.text("chip")) g.chip = *v;
    const std::pair<const char*, int*> lines[] = {{"rest_line", &g.rest_line},
                                                  {"pose_line", &g.pose_line},
                                                  {"record_line", &g.record_line},
                                                  {"led_line", &g.led_line}};
    for (const auto& [key, field] : lines) {
        if (auto v = r.intIn(key, 0, 1023)) *field = *v;
    }
    for (std::size_t i = 1; i < std::size(lines); ++i) {
        for (std::size_t j = 0; j < i; ++j) {
            if (*lines[i].second != *lines[j].second) continue;
            const char* key = r.has(lines[i].first) ? lines[i].first : lines[j].first;
            r.failKey(key, std::string(lines[i].first) + " and " + lines[j].first +
                               " are both line " + std::to_string(*lines[i].second));
        }
    }
    if (auto v = r.boolean("active_low")) g.active_low = *v;
    if (auto v = r.intIn("debounce_ms", 0, 1000)) g.debounce_ms = *v;
}

// A slate, take subject or box name ends up in file names and OSC strings: printable, no
// path separators.
bool isNameText(std::string_view s) {
    return !s.empty() && s.size() <= 64 &&
           std::none_of(s.begin(), s.end(), [](unsigned char c) {
               return c < ' ' || c == 127 || c == '/' || c == '\\';
           });
}

void parseRecording(const TableReader& r, RecordingConfig& rec) {
    r.allowOnly({"dir", "min_free_mb", "livelink_csv", "slate", "video", "video_width",
                 "video_quality"});
    if (auto v = r.text("dir")) rec.dir = *v;
    if (auto v = r.intIn("min_free_mb", 0, 1'000'000)) rec.min_free_mb = *v;
    if (auto v = r.boolean("livelink_csv")) rec.livelink_csv = *v;
    if (auto v = r.string("slate")) {
        if (!isNameText(*v)) {
            r.failKey("slate", "expected 1-64 printable characters without '/', got " + quoted(*v));
        }
        rec.slate = *v;
    }
    if (auto v = r.boolean("video")) rec.video = *v;
    if (auto v = r.intIn("video_width", 64, 4096)) {
        if (*v % 2 != 0) r.failKey("video_width", "must be even");
        rec.video_width = *v;
    }
    if (auto v = r.intIn("video_quality", 10, 100)) rec.video_quality = *v;
}

void parseBox(const TableReader& r, BoxConfig& box) {
    r.allowOnly({"name", "advertise"});
    if (auto v = r.string("name")) {
        if (!isNameText(*v)) {
            r.failKey("name", "expected 1-64 printable characters without '/', got " + quoted(*v));
        }
        box.name = *v;
    }
    if (auto v = r.boolean("advertise")) box.advertise = *v;
}

void parseTimecode(const TableReader& r, TimecodeConfig& tc) {
    r.allowOnly({"rate", "source", "ltc_device", "ltc_sample_rate"});
    if (auto v = r.integer("rate")) {
        if (!isTimecodeRate(static_cast<int>(*v)) || *v != static_cast<int>(*v)) {
            r.failKey("rate", "expected 24, 25, 30, 50 or 60, got " + std::to_string(*v));
        }
        tc.rate = static_cast<int>(*v);
    }
    if (auto v = r.choice<TimecodeSource>(
            "source", {{"clock", TimecodeSource::Clock}, {"ltc", TimecodeSource::Ltc}})) {
        tc.source = *v;
    }
    if (auto v = r.text("ltc_device")) tc.ltc_device = *v;
    if (auto v = r.intIn("ltc_sample_rate", 8000, 192000)) tc.ltc_sample_rate = *v;
}

void parseRemote(const TableReader& r, RemoteConfig& remote) {
    r.allowOnly({"enabled", "listen", "allow", "send_target"});
    if (auto v = r.string("send_target")) {
        if (!config_detail::isHostPort(*v)) {
            r.failKey("send_target",
                      "expected host:port (e.g. \"192.168.1.10:8000\"), got " + quoted(*v));
        }
        remote.send_target = *v;
    }
    if (auto v = r.boolean("enabled")) remote.enabled = *v;
    if (auto v = r.string("listen")) {
        if (!config_detail::isHostPort(*v, true)) {
            r.failKey("listen", "expected host:port (e.g. \"0.0.0.0:8000\"), got " + quoted(*v));
        }
        remote.listen = *v;
    }
    if (const toml::node* node = r.find("allow")) {
        const auto* array = node->as_array();
        if (array == nullptr) {
            r.failKey("allow", "expected an array of networks (e.g. [\"192.168.1.0/24\"])");
        }
        remote.allow.clear();
        for (const toml::node& item : *array) {
            const auto* text = item.as_string();
            std::optional<Ipv4Network> net;
            if (text != nullptr) net = parseIpv4Network(text->get());
            if (!net) {
                fail(r.file(), config_detail::lineOf(item),
                     r.context() + " allow: expected an IPv4 network such as \"192.168.1.0/24\"" +
                         (text != nullptr ? ", got " + quoted(text->get()) : std::string()));
            }
            remote.allow.push_back(*net);
        }
    }
}

bool isOscAddress(std::string_view prefix) {
    return prefix.size() >= 2 && prefix.front() == '/' && prefix.back() != '/' &&
           prefix.find_first_of(" \t#*,?[]{}") == std::string_view::npos;
}

OutputConfig parseOutput(const TableReader& r) {
    r.allowOnly({"type", "target", "names", "prefix", "subject", "mirror"});
    OutputConfig out;
    out.line = r.line();
    const auto type = r.choice<OutputType>(
        "type",
        {{"vmc", OutputType::Vmc}, {"osc", OutputType::Osc}, {"livelink", OutputType::LiveLink}});
    if (!type) r.missing("type");
    out.type = *type;
    const std::string target = r.requireText("target");
    if (!config_detail::isHostPort(target)) {
        r.failKey("target",
                  "expected host:port (e.g. \"192.168.1.20:39539\"), got " + quoted(target));
    }
    out.target = target;
    // Keys that only one type uses are errors elsewhere: they would be silently ignored.
    const auto onlyFor = [&](std::string_view key, OutputType wanted, const char* name) {
        if (r.has(key) && out.type != wanted) {
            r.failKey(key, std::string("only applies to type \"") + name + "\"");
        }
    };
    onlyFor("prefix", OutputType::Osc, "osc");
    onlyFor("subject", OutputType::LiveLink, "livelink");
    onlyFor("mirror", OutputType::LiveLink, "livelink");
    if (r.has("names") && out.type == OutputType::LiveLink) {
        r.failKey("names", "does not apply to type \"livelink\" (its packet has a fixed order)");
    }
    if (auto v = r.choice<NameStyle>("names", {{"camel", NameStyle::Camel},
                                               {"pascal", NameStyle::Pascal},
                                               {"underscore", NameStyle::Underscore}})) {
        out.names = *v;
    }
    if (auto v = r.string("prefix")) {
        if (!isOscAddress(*v)) {
            r.failKey("prefix", "expected an OSC address such as \"/facebox\", got " + quoted(*v));
        }
        out.prefix = *v;
    }
    if (auto v = r.text("subject")) {
        if (v->size() > 128) r.failKey("subject", "longer than 128 bytes");
        out.subject = *v;
    }
    if (auto v = r.boolean("mirror")) out.mirror = *v;
    return out;
}

std::vector<OutputConfig> parseOutputs(const std::string& file, const toml::table& root) {
    std::vector<OutputConfig> outputs;
    const toml::node* node = root.get("output");
    if (node == nullptr) return outputs;
    const auto* array = node->as_array();
    if (array == nullptr) {
        fail(file, config_detail::lineOf(*node),
             "output: expected [[output]] (an array of tables), got " +
                 config_detail::typeName(*node));
    }
    for (std::size_t i = 0; i < array->size(); ++i) {
        const std::string context = "output #" + std::to_string(i + 1);
        const auto* table = (*array)[i].as_table();
        if (table == nullptr) {
            fail(file, config_detail::lineOf((*array)[i]), context + ": expected a table");
        }
        OutputConfig out = parseOutput(TableReader(file, *table, context));
        for (std::size_t j = 0; j < outputs.size(); ++j) {
            if (outputs[j].type == out.type && outputs[j].target == out.target) {
                fail(file, out.line,
                     context + ": same type and target as output #" + std::to_string(j + 1) +
                         " (line " + std::to_string(outputs[j].line) + ")");
            }
        }
        outputs.push_back(std::move(out));
    }
    return outputs;
}

Config parseRoot(const std::string& file, const toml::table& root) {
    TableReader(file, root, "")
        .allowOnly({"camera", "tracking", "smoothing", "solver", "calibration", "marker", "group",
                    "blendshape", "eye", "eyes", "http", "output", "gpio", "recording", "box",
                    "timecode", "remote"});
    Config config;
    config.path = file;
    withSection(file, root, "camera", [&](const TableReader& r) { parseCamera(r, config.camera); });
    withSection(file, root, "tracking",
                [&](const TableReader& r) { parseTracking(r, config.pipeline.tracking); });
    withSection(file, root, "smoothing",
                [&](const TableReader& r) { parseSmoothing(r, config.pipeline.smoothing); });
    withSection(file, root, "solver",
                [&](const TableReader& r) { parseSolver(r, config.pipeline.solver); });
    withSection(file, root, "calibration",
                [&](const TableReader& r) { parseCalibration(r, config.calibration); });
    withSection(file, root, "eyes",
                [&](const TableReader& r) { parseEyes(r, config.pipeline.eyes); });
    config.layout = config_detail::parseLayout(file, root, config.camera);
    withSection(file, root, "http", [&](const TableReader& r) { parseHttp(r, config.http); });
    config.outputs = parseOutputs(file, root);
    withSection(file, root, "gpio", [&](const TableReader& r) {
        config.gpio.emplace();
        parseGpio(r, *config.gpio);
    });
    withSection(file, root, "recording",
                [&](const TableReader& r) { parseRecording(r, config.recording); });
    withSection(file, root, "box", [&](const TableReader& r) { parseBox(r, config.box); });
    withSection(file, root, "timecode",
                [&](const TableReader& r) { parseTimecode(r, config.timecode); });
    withSection(file, root, "remote",
                [&](const TableReader& r) { parseRemote(r, config.remote); });
    return config;
}

}  // namespace

std::optional<Ipv4Network> parseIpv4Network(std::string_view text) {
    std::uint32_t address = 0;
    int parts = 0, prefix = 32;
    std::size_t i = 0;
    while (parts < 4) {
        if (i >= text.size() || text[i] < '0' || text[i] > '9') return std::nullopt;
        unsigned value = 0;
        std::size_t digits = 0;
        while (i < text.size() && text[i] >= '0' && text[i] <= '9' && digits < 4) {
            value = value * 10 + static_cast<unsigned>(text[i++] - '0');
            ++digits;
        }
        if (value > 255 || digits > 3) return std::nullopt;
        address = address << 8 | value;
        if (++parts < 4) {
            if (i >= text.size() || text[i] != '.') return std::nullopt;
            ++i;
        }
    }
    if (i < text.size()) {
        if (text[i] != '/' || i + 1 >= text.size() || text.size() - i > 3) return std::nullopt;
        prefix = 0;
        for (++i; i < text.size(); ++i) {
            if (text[i] < '0' || text[i] > '9') return std::nullopt;
            prefix = prefix * 10 + (text[i] - '0');
        }
        if (prefix > 32) return std::nullopt;
    }
    Ipv4Network net;
    net.prefix = prefix;
    net.address = address & (prefix == 0 ? 0u : ~0u << (32 - prefix));
    return net;
}

Config parseConfig(const std::string& text, const std::string& name) {
    toml::table root;
    try {
        root = toml::parse(std::string_view(text), std::string_view(name));
    } catch (const toml::parse_error& e) {
        fail(name, static_cast<int>(e.source().begin.line), std::string(e.description()));
    }
    return parseRoot(name, root);
}

Config loadConfig(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw ConfigError(path + ": cannot read: " + std::strerror(errno));
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) throw ConfigError(path + ": read error: " + std::strerror(errno));
    return parseConfig(text.str(), path);
}

const char* outputTypeName(OutputType type) {
    switch (type) {
        case OutputType::Vmc:
            return "vmc";
        case OutputType::Osc:
            return "osc";
        case OutputType::LiveLink:
            return "livelink";
    }
    return "?";
}

namespace {

const char* nameStyleName(NameStyle style) {
    switch (style) {
        case NameStyle::Camel:
            return "camel";
        case NameStyle::Pascal:
            return "pascal";
        case NameStyle::Underscore:
            return "underscore";
    }
    return "?";
}

// `head` then the items separated by spaces, wrapped at 100 columns under `indent`.
void appendWrapped(std::string& out, const std::string& head, const std::string& indent,
                   const std::vector<std::string>& items) {
    std::string line = head;
    for (const auto& item : items) {
        if (line.size() + 1 + item.size() > 100 && line.size() > indent.size()) {
            out += line + "\n";
            line = indent;
        } else if (!line.empty() && line.back() != ' ') {
            line += ' ';
        }
        line += item;
    }
    out += line + "\n";
}

std::string plural(std::size_t n, const char* word) {
    return std::to_string(n) + " " + word + (n == 1 ? "" : "s");
}

void appendRegion(std::string& out, const Layout& layout, int region) {
    std::vector<std::string> markers;
    std::size_t blue = 0;
    for (const MarkerDef& m : layout.markers) {
        if (m.region != region) continue;
        markers.push_back(m.name);
        if (m.color == MarkerColor::Blue) ++blue;
    }
    std::size_t groups = 0, blendshapes = 0;
    for (const BlendshapeDef& b : layout.blendshapes) {
        if (layout.groups[b.group].region == region) ++blendshapes;
    }
    for (const GroupDef& g : layout.groups) groups += g.region == region ? 1 : 0;
    out += "region " + layout.regions[region] + ": " + plural(markers.size(), "marker") + " (" +
           std::to_string(blue) + " blue, " + std::to_string(markers.size() - blue) + " green), " +
           plural(groups, "group") + ", " + plural(blendshapes, "blendshape") + "\n";
    appendWrapped(out, "  markers:", "    ", markers);
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        if (layout.groups[g].region != region) continue;
        std::vector<std::string> names;
        for (const BlendshapeDef& b : layout.blendshapes) {
            if (b.group == static_cast<int>(g)) names.push_back(b.name);
        }
        appendWrapped(out, "  group " + layout.groups[g].name + ":", "    ", names);
    }
}

}  // namespace

std::string configSummary(const Config& config) {
    const Layout& layout = config.layout;
    const CameraConfig& cam = config.camera;
    std::string out =
        (config.path.empty() ? std::string("built-in config") : config.path) + ": ok\n";
    out += "camera: " + cam.source + ", " + std::to_string(cam.width) + "x" +
           std::to_string(cam.height) + " @ " + config_detail::formatNumber(cam.fps) + " fps, " +
           cam.pixel_format;
    if (!cam.controls.empty()) out += ", " + plural(cam.controls.size(), "control");
    if (cam.lens) {
        const LensConfig& l = *cam.lens;
        const auto n = [](double v) { return config_detail::formatNumber(v); };
        out += "\nlens: " + std::string(l.model == LensConfig::Model::Fisheye ? "fisheye" : "pinhole") +
               ", fx " + n(l.fx) + ", fy " + n(l.fy) + ", centre " + n(l.cx) + ", " + n(l.cy) +
               ", k1 " + n(l.k1) + ", k2 " + n(l.k2) +
               (l.model == LensConfig::Model::Fisheye
                    ? ", k3 " + n(l.k3) + ", k4 " + n(l.k4)
                    : ", p1 " + n(l.p1) + ", p2 " + n(l.p2) + ", k3 " + n(l.k3)) +
               " (marker centres undistorted; profiles in undistorted pixels)";
    } else {
        out += "\nlens: none (marker centres as the picture gives them)";
    }
    out += "\nlayout: " + plural(layout.markers.size(), "marker") + " in " +
           plural(layout.regions.size(), "region") + ", " + plural(layout.groups.size(), "group") +
           ", " + plural(layout.blendshapes.size(), "blendshape") + "\n";
    for (std::size_t r = 0; r < layout.regions.size(); ++r) {
        appendRegion(out, layout, static_cast<int>(r));
    }
    std::vector<std::string> eyes;
    for (const EyeDef& e : layout.eyes) {
        std::string item = e.side == EyeSide::Left ? "left" : "right";
        item += " (" + std::to_string(e.window_w) + "x" + std::to_string(e.window_h) + " from";
        for (const int a : e.anchors)
            item += " " + layout.markers[static_cast<std::size_t>(a)].name;
        eyes.push_back(item + (&e == &layout.eyes.back() ? ")" : ");"));
    }
    if (eyes.empty()) eyes.emplace_back("none");
    appendWrapped(out, "eyes:", "  ", eyes);
    if (!layout.eyes.empty()) {
        const EyeParams& p = config.pipeline.eyes;
        const auto n = [](float v) { return config_detail::formatNumber(v); };
        out += "eye channels: 7 per eye after the blendshapes; calibration adds 7 eye steps (marks " +
               n(p.look_side_deg) + " deg to each side, " + n(p.look_up_deg) + " up, " +
               n(p.look_down_deg) + " down; eyeLook* full at " + n(p.look_full_deg) +
               " deg; gaze smoothing " + (p.smoothing ? "one_euro" : "none") + ")\n";
    }
    std::vector<std::string> outputs;
    for (const OutputConfig& o : config.outputs) {
        std::string item = std::string(outputTypeName(o.type)) + " " + o.target;
        if (o.type == OutputType::LiveLink) {
            item += std::string(" (subject ") + o.subject + (o.mirror ? ", mirrored)" : ")");
        } else {
            item += std::string(" (") + nameStyleName(o.names) +
                    (o.type == OutputType::Osc ? ", " + o.prefix : std::string()) + ")";
        }
        outputs.push_back(item + (&o == &config.outputs.back() ? "" : ";"));
    }
    if (outputs.empty()) outputs.emplace_back("none");
    appendWrapped(out, "outputs:", "  ", outputs);
    out += "http: " + config.http.listen +
           (config.http.token.empty() ? " (no token)" : " (token set)");
    if (config.gpio) {
        const GpioConfig& g = *config.gpio;
        out += "\ngpio: " + g.chip + " rest " + std::to_string(g.rest_line) + ", pose " +
               std::to_string(g.pose_line) + ", record " + std::to_string(g.record_line) +
               ", led " + std::to_string(g.led_line) + (g.active_low ? " (active low)" : "");
    } else {
        out += "\ngpio: none (no buttons)";
    }
    return out + "\n";
}

}  // namespace facebox
