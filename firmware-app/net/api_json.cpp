// JSON and Prometheus texts of the HTTP API (see api_json.hpp, docs/API.md).
#include "firmware-app/net/api_json.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "hal/button_logic.hpp"

namespace facebox::net {

using nlohmann::json;

void LatencyStats::add(double ms) {
    std::size_t b = 0;
    while (b < kBucketsMs.size() && ms > kBucketsMs[b]) ++b;
    ++buckets_[b];
    ++count_;
    sum_ms_ += ms;
    recent_[recent_next_] = ms;
    recent_next_ = (recent_next_ + 1) % recent_.size();
    recent_size_ = std::min(recent_size_ + 1, recent_.size());
}

double LatencyStats::percentile(double p) const {
    if (recent_size_ == 0) return 0.0;
    std::vector<double> v(recent_.begin(), recent_.begin() + static_cast<std::ptrdiff_t>(recent_size_));
    const auto k = static_cast<std::size_t>(
        std::clamp(std::ceil(p / 100.0 * static_cast<double>(v.size())) - 1.0, 0.0,
                   static_cast<double>(v.size() - 1)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
}

std::array<std::uint64_t, LatencyStats::kBucketsMs.size() + 1> LatencyStats::cumulative() const {
    std::array<std::uint64_t, kBucketsMs.size() + 1> out{};
    std::uint64_t sum = 0;
    for (std::size_t i = 0; i < buckets_.size(); ++i) {
        sum += buckets_[i];
        out[i] = sum;
    }
    return out;
}

namespace {

std::string hex4(std::uint16_t v) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "%04x", v);
    return buf;
}

json cameraJson(const CameraStatus& c) {
    json j = {{"state", toString(c.state)},
              {"streaming", c.streaming},
              {"backend", c.info.backend},
              {"description", c.info.description},
              {"device", c.info.device},
              {"driver", c.info.driver},
              {"card", c.info.card},
              {"width", c.info.width},
              {"height", c.info.height},
              {"fps", c.info.fps},
              {"pixel_format", c.info.pixel_format},
              {"timestamps", c.info.timestamps},
              {"error", c.error_text},
              {"frames", c.frames},
              {"bad_frames", c.bad_frames},
              {"dropped", c.dropped},
              {"timeouts", c.timeouts},
              {"losses", c.losses}};
    if (c.info.usb) {
        const UsbDeviceInfo& u = *c.info.usb;
        j["usb"] = {{"vendor_id", hex4(u.vendor_id)}, {"product_id", hex4(u.product_id)},
                    {"manufacturer", u.manufacturer}, {"product", u.product},
                    {"serial", u.serial},             {"speed", u.speed},
                    {"bus", u.bus},                   {"address", u.address}};
    } else {
        j["usb"] = nullptr;
    }
    return j;
}

double us(std::int64_t ns) { return static_cast<double>(ns) * 1e-3; }

}  // namespace

json takeJson(const TakeInfo& t) {
    json j = {{"id", t.id},         {"name", t.name},     {"state", t.state},
              {"started_utc", t.started_utc}, {"frames", t.frames}, {"duration_s", t.duration_s}};
    if (!t.error.empty()) j["error"] = t.error;
    if (!t.slate.empty()) {
        j["slate"] = t.slate;
        j["take_number"] = t.take_number;
        j["subject"] = t.subject;
    }
    if (!t.timecode_start.empty()) j["timecode_start"] = t.timecode_start;
    if (!t.livelink_csv.empty()) j["livelink_csv"] = t.livelink_csv;
    if (!t.video.empty()) {
        j["video"] = t.video;
        j["video_frames"] = t.video_frames;
        j["video_dropped"] = t.video_dropped;
    }
    return j;
}

json calibrationJson(const CalibrationStatus& c, int capture_frames) {
    return {{"active", c.active},
            {"capturing", c.capturing},
            {"step", c.step},
            {"steps", c.steps},
            {"group", c.group},
            {"blendshapes", c.blendshapes},
            {"instruction", c.instruction},
            {"captured_frames", c.captured_frames},
            {"capture_frames", capture_frames},
            {"last_error", c.last_error}};
}

namespace {

// [camera.lens] as configured (null: none, positions used as the picture gives them).
json lensJson(const std::optional<LensConfig>& lens) {
    if (!lens) return nullptr;
    const bool fisheye = lens->model == LensConfig::Model::Fisheye;
    json j = {{"model", fisheye ? "fisheye" : "pinhole"}, {"fx", lens->fx}, {"fy", lens->fy},
              {"cx", lens->cx},  {"cy", lens->cy},  {"k1", lens->k1}, {"k2", lens->k2}};
    if (fisheye) {
        j["k3"] = lens->k3;
        j["k4"] = lens->k4;
    } else {
        j["p1"] = lens->p1;
        j["p2"] = lens->p2;
        j["k3"] = lens->k3;
    }
    return j;
}

}  // namespace

json timecodeJson(const TimecodeStatus& t) {
    json j = {{"rate", t.rate},
              {"source", t.source},
              {"using", t.using_source},
              {"current", formatTimecode(t.current)},
              {"clock",
               {{"synchronised", t.clock.synchronised},
                {"est_error_us", t.clock.est_error_us},
                {"max_error_us", t.clock.max_error_us}}}};
    if (t.ltc_enabled) {
        j["ltc"] = {{"device", t.ltc.device},
                    {"running", t.ltc.running},
                    {"locked", t.ltc_locked},
                    {"offset_ms", t.ltc_offset_ms ? json(*t.ltc_offset_ms) : json(nullptr)},
                    {"last", t.ltc.frames > 0 ? json(formatTimecode(t.ltc.last)) : json(nullptr)},
                    {"rate", t.ltc.ltc_rate},
                    {"frames", t.ltc.frames},
                    {"error", t.ltc.error}};
    }
    if (!t.warning.empty()) j["warning"] = t.warning;
    return j;
}

json statusJson(const DaemonStatus& s, const Config& config, const NetStats& net) {
    const Layout& layout = config.layout;
    json markers = json::array();
    for (std::size_t m = 0; m < layout.markers.size() && m < s.latest.markers.size(); ++m) {
        const MarkerObservation& o = s.latest.markers[m];
        markers.push_back({{"name", layout.markers[m].name},
                           {"color", layout.markers[m].color == MarkerColor::Blue ? "blue" : "green"},
                           {"x", o.pos.x},
                           {"y", o.pos.y},
                           {"lost", o.lost}});
    }
    json shapes = json::array();
    for (std::size_t j = 0; j < layout.blendshapes.size() && j < s.latest.weights.size(); ++j) {
        shapes.push_back({{"name", layout.blendshapes[j].name}, {"value", s.latest.weights[j]}});
    }
    // The eye channels after them, marked so the page can show them apart.
    for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
        for (int c = 0; c < kEyeChannelsPerEye; ++c) {
            const std::size_t i = e * kEyeChannelsPerEye + static_cast<std::size_t>(c);
            if (i >= s.latest.eye_weights.size()) break;
            shapes.push_back({{"name", eyeChannelName(layout.eyes[e].side, c)},
                              {"value", s.latest.eye_weights[i]},
                              {"eye", true}});
        }
    }
    json residuals = json::array();
    for (std::size_t r = 0; r < layout.regions.size() && r < s.latest.residuals.size(); ++r) {
        residuals.push_back({{"region", layout.regions[r]}, {"value", s.latest.residuals[r]}});
    }
    json eyes = json::array();
    for (std::size_t e = 0; e < layout.eyes.size() && e < s.latest.eyes.size(); ++e) {
        const EyeObservation& o = s.latest.eyes[e];
        eyes.push_back({{"side", layout.eyes[e].side == EyeSide::Left ? "left" : "right"},
                        {"found", o.found},
                        {"confidence", o.confidence},
                        {"pupil", {{"x", o.pupil.x}, {"y", o.pupil.y}}},
                        {"upper_lid", o.upper_lid},
                        {"lower_lid", o.lower_lid},
                        {"aperture", o.aperture},
                        {"iris_radius", o.iris_radius},
                        {"yaw", e * 2 < s.latest.eye_angles.size() ? s.latest.eye_angles[e * 2] : 0.0F},
                        {"pitch", e * 2 + 1 < s.latest.eye_angles.size() ? s.latest.eye_angles[e * 2 + 1] : 0.0F}});
    }
    json outputs = json::array();
    for (const OutputStats& o : net.outputs) {
        outputs.push_back({{"type", o.type}, {"target", o.target}, {"packets", o.packets},
                           {"errors", o.errors}, {"last_error", o.last_error}});
    }
    json take = takeJson(s.take.current);
    take["recording"] = s.take.recording;
    take["last_error"] = s.take.last_error;
    take["dropped"] = s.take.dropped;
    take["failed"] = s.take.failed;
    json recovered = json::array();
    for (const TakeInfo& t : s.take.recovered) recovered.push_back(takeJson(t));
    take["recovered"] = recovered;
    return {{"box",
             {{"name", config.box.name},
              {"discovery",
               {{"advertise", config.box.advertise},
                {"state", net.discovery.state},
                {"name", net.discovery.name},
                {"warning", net.discovery.warning}}}}},
            {"state", std::string(boxStateName(s.state))},
            {"led", std::string(ledStateName(s.led))},
            {"uptime_s", static_cast<double>(s.uptime_ns) * 1e-9},
            {"fps", s.fps},
            {"frames", s.frames},
            {"dropped_frames", s.frames_replaced + s.camera.dropped},
            {"latency_ms", {{"p50", net.latency_p50_ms}, {"p99", net.latency_p99_ms}}},
            {"stages_us",
             {{"track", us(s.latest.track_ns)},
              {"eyes", us(s.latest.eyes_ns)},
              {"smooth", us(s.latest.smooth_ns)},
              {"solve", us(s.latest.solve_ns)}}},
            {"camera", cameraJson(s.camera)},
            {"lens", lensJson(config.camera.lens)},
            {"markers", markers},
            {"lost", s.latest.lost},
            {"solved", s.latest.solved},
            {"blendshapes", shapes},
            {"residuals", residuals},
            {"eyes", eyes},
            {"slip",
             {{"rigid_markers", s.latest.slip.markers},
              {"dx", s.latest.slip.moved.x},
              {"dy", s.latest.slip.moved.y},
              {"angle_deg", s.latest.slip.angle * 57.29577951308232},
              {"scale", s.latest.slip.scale}}},
            {"calibration", calibrationJson(s.calibration, config.calibration.capture_frames)},
            {"profile",
             {{"name", s.profile}, {"warnings", s.profile_warnings}, {"error", s.profile_error}}},
            {"take", take},
            {"buttons", s.buttons},
            {"usb_hotplug", s.usb_hotplug},
            {"outputs", outputs},
            {"websocket_clients", net.websocket_clients},
            {"network",
             {{"http_connections", net.http_connections},
              {"max_clients", net.max_clients},
              {"http_refused", net.http_refused},
              {"http_requests", net.http_requests},
              {"http_errors", net.http_errors},
              {"accept_errors", net.accept_errors}}},
            {"websocket",
             [&] {
                 json list = json::array();
                 for (const WebSocketClientStats& c : net.clients) {
                     list.push_back({{"peer", c.peer}, {"sent", c.sent}, {"dropped", c.dropped}});
                 }
                 return list;
             }()},
            {"auth_required", net.auth_required},
            {"remote",
             {{"enabled", net.remote.enabled},
              {"listen", net.remote.listen},
              {"error", net.remote.error},
              {"received", net.remote.received},
              {"refused", net.remote.refused},
              {"bad", net.remote.bad},
              {"send_target", net.remote.send_target},
              {"livelink_addresses", net.remote.livelink_addresses},
              {"transfers", net.remote.transfers}}},
            {"stage", {{"slate", s.take.slate}, {"next_take", s.take.next_take}}},
            {"timecode", timecodeJson(s.timecode)}};
}

namespace {

nlohmann::ordered_json weightsObject(const FrameResult& r, const Layout& layout) {
    nlohmann::ordered_json w = nlohmann::ordered_json::object();
    for (std::size_t j = 0; j < layout.blendshapes.size() && j < r.weights.size(); ++j) {
        w[layout.blendshapes[j].name] = r.weights[j];
    }
    for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
        for (int c = 0; c < kEyeChannelsPerEye; ++c) {
            const std::size_t i = e * kEyeChannelsPerEye + static_cast<std::size_t>(c);
            if (i < r.eye_weights.size()) w[eyeChannelName(layout.eyes[e].side, c)] = r.eye_weights[i];
        }
    }
    return w;
}

// {"leftEyeYaw": radians, "leftEyePitch": ..., ...}: yaw > 0 toward the actor's left, pitch > 0 up.
nlohmann::ordered_json eyeAnglesObject(const FrameResult& r, const Layout& layout) {
    nlohmann::ordered_json a = nlohmann::ordered_json::object();
    for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
        for (int k = 0; k < kEyeAnglesPerEye; ++k) {
            const std::size_t i = e * kEyeAnglesPerEye + static_cast<std::size_t>(k);
            if (i < r.eye_angles.size()) a[eyeAngleName(layout.eyes[e].side, k)] = r.eye_angles[i];
        }
    }
    return a;
}

}  // namespace

nlohmann::ordered_json weightsJson(const FrameResult& r, const Layout& layout) {
    nlohmann::ordered_json j = nlohmann::ordered_json::object();
    j["frame"] = r.frame;
    j["timestamp_ns"] = r.timestamp_ns;
    j["time_s"] = static_cast<double>(r.timestamp_ns) * 1e-9;
    j["timecode"] = formatTimecode(r.timecode);
    j["subframe"] = r.timecode.subframe;
    j["solved"] = r.solved;
    j["weights"] = weightsObject(r, layout);
    if (!layout.eyes.empty()) j["eye_angles"] = eyeAnglesObject(r, layout);
    return j;
}

std::string frameMessage(const FrameResult& r, const Layout& layout) {
    nlohmann::ordered_json j = nlohmann::ordered_json::object();
    j["type"] = "frame";
    j["frame"] = r.frame;
    j["timestamp_ns"] = r.timestamp_ns;
    j["timecode"] = formatTimecode(r.timecode);
    j["subframe"] = r.timecode.subframe;
    j["solved"] = r.solved;
    j["weights"] = weightsObject(r, layout);
    if (!layout.eyes.empty()) j["eye_angles"] = eyeAnglesObject(r, layout);
    nlohmann::ordered_json markers = nlohmann::ordered_json::array();
    for (std::size_t m = 0; m < layout.markers.size() && m < r.markers.size(); ++m) {
        nlohmann::ordered_json o = nlohmann::ordered_json::object();
        o["name"] = layout.markers[m].name;
        o["x"] = r.markers[m].pos.x;
        o["y"] = r.markers[m].pos.y;
        o["lost"] = r.markers[m].lost;
        markers.push_back(std::move(o));
    }
    j["markers"] = std::move(markers);
    nlohmann::ordered_json residuals = nlohmann::ordered_json::object();
    for (std::size_t g = 0; g < layout.regions.size() && g < r.residuals.size(); ++g) {
        residuals[layout.regions[g]] = r.residuals[g];
    }
    j["residuals"] = std::move(residuals);
    return j.dump();
}

namespace {

// Prometheus label values: backslash, double quote and newline escaped.
std::string label(const std::string& v) {
    std::string out;
    for (char c : v) {
        if (c == '\\' || c == '"') out += '\\';
        if (c == '\n') {
            out += "\\n";
            continue;
        }
        out += c;
    }
    return out;
}

class Metrics {
  public:
    void family(const char* name, const char* type, const char* help) {
        out_ << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
    }
    template <class T>
    void value(const std::string& name, T v, const std::string& labels = "") {
        out_ << name;
        if (!labels.empty()) out_ << '{' << labels << '}';
        out_ << ' ' << v << '\n';
    }
    std::string str() const { return out_.str(); }

  private:
    std::ostringstream out_;
};

}  // namespace

std::string metricsText(const DaemonStatus& s, const Config& config, const NetStats& net) {
    Metrics m;
    m.family("facebox_frames_total", "counter", "Frames processed by the pipeline.");
    m.value("facebox_frames_total", s.frames);
    m.family("facebox_fps", "gauge", "Frames processed per second, over the last second.");
    m.value("facebox_fps", s.fps);
    m.family("facebox_dropped_frames_total", "counter",
             "Camera frames never processed, by reason.");
    m.value("facebox_dropped_frames_total", s.frames_replaced, "reason=\"pipeline_busy\"");
    m.value("facebox_dropped_frames_total", s.camera.dropped, "reason=\"camera\"");
    m.value("facebox_dropped_frames_total", s.camera.bad_frames, "reason=\"corrupt\"");
    m.family("facebox_stage_seconds", "gauge", "Time of the last frame per pipeline stage.");
    m.value("facebox_stage_seconds", static_cast<double>(s.latest.track_ns) * 1e-9, "stage=\"track\"");
    m.value("facebox_stage_seconds", static_cast<double>(s.latest.smooth_ns) * 1e-9, "stage=\"smooth\"");
    m.value("facebox_stage_seconds", static_cast<double>(s.latest.solve_ns) * 1e-9, "stage=\"solve\"");
    m.family("facebox_markers_lost", "gauge", "Markers lost in the latest frame.");
    m.value("facebox_markers_lost", s.latest.lost);
    if (net.latency != nullptr) {
        m.family("facebox_latency_seconds", "histogram", "Capture timestamp to UDP send.");
        const auto cumulative = net.latency->cumulative();
        for (std::size_t i = 0; i < LatencyStats::kBucketsMs.size(); ++i) {
            char le[32];
            std::snprintf(le, sizeof le, "le=\"%g\"", LatencyStats::kBucketsMs[i] / 1000.0);
            m.value("facebox_latency_seconds_bucket", cumulative[i], le);
        }
        m.value("facebox_latency_seconds_bucket", cumulative.back(), "le=\"+Inf\"");
        m.value("facebox_latency_seconds_sum", net.latency->sumMs() / 1000.0);
        m.value("facebox_latency_seconds_count", net.latency->count());
    }
    m.family("facebox_output_packets_total", "counter", "UDP datagrams sent per output.");
    for (const OutputStats& o : net.outputs) {
        m.value("facebox_output_packets_total", o.packets,
                "type=\"" + o.type + "\",target=\"" + label(o.target) + "\"");
    }
    m.family("facebox_output_errors_total", "counter", "UDP send errors per output.");
    for (const OutputStats& o : net.outputs) {
        m.value("facebox_output_errors_total", o.errors,
                "type=\"" + o.type + "\",target=\"" + label(o.target) + "\"");
    }
    m.family("facebox_websocket_clients", "gauge", "Connected /api/stream clients.");
    m.value("facebox_websocket_clients", net.websocket_clients);
    m.family("facebox_websocket_messages_total", "counter", "/api/stream messages sent.");
    m.value("facebox_websocket_messages_total", net.websocket_messages);
    m.family("facebox_websocket_dropped_total", "counter",
             "/api/stream frames skipped for clients that read too slowly.");
    m.value("facebox_websocket_dropped_total", net.websocket_dropped);
    m.family("facebox_remote_messages_total", "counter", "OSC remote verbs handled.");
    m.value("facebox_remote_messages_total", net.remote.received);
    m.family("facebox_remote_refused_total", "counter",
             "OSC remote datagrams refused: the sender is outside [remote] allow.");
    m.value("facebox_remote_refused_total", net.remote.refused);
    m.family("facebox_http_requests_total", "counter", "HTTP requests answered.");
    m.value("facebox_http_requests_total", net.http_requests);
    m.family("facebox_http_connections", "gauge", "Open TCP connections (HTTP, WebSocket, MJPEG).");
    m.value("facebox_http_connections", net.http_connections);
    m.family("facebox_http_refused_total", "counter",
             "Connections refused over http.max_clients or http.max_clients_per_address.");
    m.value("facebox_http_refused_total", net.http_refused);
    m.family("facebox_http_accept_errors_total", "counter",
             "accept() failures, e.g. out of file descriptors.");
    m.value("facebox_http_accept_errors_total", net.accept_errors);
    m.family("facebox_camera_state", "gauge", "1 for the camera's current state.");
    for (CameraState st : {CameraState::Absent, CameraState::Opening, CameraState::Streaming,
                           CameraState::Lost}) {
        m.value("facebox_camera_state", st == s.camera.state ? 1 : 0,
                std::string("state=\"") + toString(st) + "\"");
    }
    m.family("facebox_camera_losses_total", "counter", "Times the camera went away.");
    m.value("facebox_camera_losses_total", s.camera.losses);
    m.family("facebox_recording", "gauge", "1 while a take is being recorded.");
    m.value("facebox_recording", s.take.recording ? 1 : 0);
    m.family("facebox_calibrating", "gauge", "1 while a live calibration runs.");
    m.value("facebox_calibrating", s.calibration.active ? 1 : 0);
    m.family("facebox_take_dropped_frames_total", "counter",
             "Frames the take writer could not keep up with.");
    m.value("facebox_take_dropped_frames_total", s.take.dropped);
    const TimecodeStatus& tc = s.timecode;
    m.family("facebox_clock_synchronised", "gauge",
             "1 when adjtimex(2) says the system clock is synchronised (NTP/PTP).");
    m.value("facebox_clock_synchronised", tc.clock.synchronised ? 1 : 0);
    m.family("facebox_clock_error_seconds", "gauge",
             "The system clock's error from adjtimex(2), by kind (estimated, maximum).");
    m.value("facebox_clock_error_seconds", tc.clock.est_error_us * 1e-6, "kind=\"estimated\"");
    m.value("facebox_clock_error_seconds", tc.clock.max_error_us * 1e-6, "kind=\"maximum\"");
    m.family("facebox_timecode_rate", "gauge", "Timecode frames per second ([timecode] rate).");
    m.value("facebox_timecode_rate", tc.rate);
    if (tc.ltc_enabled) {
        m.family("facebox_ltc_locked", "gauge", "1 while LTC is decoded (a frame within 1 s).");
        m.value("facebox_ltc_locked", tc.ltc_locked ? 1 : 0);
        m.family("facebox_ltc_frames_total", "counter", "LTC frames decoded.");
        m.value("facebox_ltc_frames_total", tc.ltc.frames);
        if (tc.ltc_offset_ms) {
            m.family("facebox_ltc_offset_seconds", "gauge",
                     "LTC time of day minus the system clock's local time of day.");
            m.value("facebox_ltc_offset_seconds", *tc.ltc_offset_ms * 1e-3);
        }
    }
    (void)config;
    return m.str();
}

}  // namespace facebox::net
