// facebox.toml (SPEC section 3) as typed structs, parsed with toml++ and checked in one
// validation pass. Every error names the file, the line and the key, e.g.
//   facebox.toml:42: marker "brow_l_1": unknown key "colour"
// and is thrown as facebox::ConfigError (a facebox::Error).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hal/camera_config.hpp"
#include "hal/gpio_config.hpp"
#include "pipeline/error.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

class ConfigError : public Error {
public:
    using Error::Error;
};


struct CalibrationConfig {
    int capture_frames = 15;
    std::string profile_dir = "/var/lib/facebox/profiles";
};

struct HttpConfig {
    std::string listen = "0.0.0.0:8080";
    std::string token;
    int preview_fps = 15;
    int preview_width = 640;
    // Open TCP connections (HTTP, WebSocket, MJPEG) in all and from one client address; the
    // rest are refused at once with 503. Kept below the process's file descriptor limit.
    int max_clients = 256;
    int max_clients_per_address = 32;
};

enum class OutputType { Vmc, Osc, LiveLink };
// "vmc" | "osc" | "livelink", as the config and the API write them.
const char* outputTypeName(OutputType type);
enum class NameStyle { Camel, Pascal, Underscore };  // jawOpen | JawOpen | eyeBlink_L

struct OutputConfig {
    OutputType type = OutputType::Vmc;
    std::string target;          // host:port
    NameStyle names = NameStyle::Camel;
    std::string prefix = "/facebox";       // osc
    std::string subject = "iPhoneXFaceAR"; // livelink
    bool mirror = false;         // livelink: swap Left/Right
    int line = 0;
};

struct RecordingConfig {
    std::string dir = "/var/lib/facebox/takes";
    // A take is refused when less is free on the disk of `dir`; a running take is stopped
    // cleanly (state "failed", reason "disk nearly full") when free space falls below half of it.
    std::int64_t min_free_mb = 100;
};

struct Config {
    std::string path;  // file it came from ("" for built-in)
    CameraConfig camera;
    PipelineParams pipeline;
    CalibrationConfig calibration;
    Layout layout;
    HttpConfig http;
    std::vector<OutputConfig> outputs;
    std::optional<GpioConfig> gpio;  // absent section: no buttons
    RecordingConfig recording;
};

// Parses and validates a config file. Throws ConfigError.
Config loadConfig(const std::string& path);
// Same, from text (tests); `name` is used in messages in place of the file name.
Config parseConfig(const std::string& text, const std::string& name);

// The summary `facebox check-config` prints: markers per region, groups, blendshapes.
std::string configSummary(const Config& config);

}  // namespace facebox
