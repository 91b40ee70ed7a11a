// facebox.toml (SPEC section 3) as typed structs, parsed with toml++ and checked in one
// validation pass. Every error names the file, the line and the key, e.g.
//   facebox.toml:42: marker "brow_l_1": unknown key "colour"
// and is thrown as facebox::ConfigError (a facebox::Error).
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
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
    std::string subject;         // livelink; "" = the box name ([box] name)
    bool mirror = false;         // livelink: swap Left/Right
    int line = 0;
};

struct RecordingConfig {
    std::string dir = "/var/lib/facebox/takes";
    // A take is refused when less is free on the disk of `dir`; a running take is stopped
    // cleanly (state "failed", reason "disk nearly full") when free space falls below half of it.
    std::int64_t min_free_mb = 100;
    // Each take also writes a Live Link Face CSV (<Slate>_<Take>_<Subject>.csv) that Unreal's
    // importer reads.
    bool livelink_csv = true;
    std::string slate = "facebox";  // the slate until /Slate or a take name sets one
    // Reference video: the camera picture scaled to video_width, MJPEG in a QuickTime .mov
    // with a timecode track (off by default: it costs a core's share on a Pi).
    bool video = false;
    int video_width = 640;
    int video_quality = 80;  // JPEG quality
};

// [box]: who this box is on a stage (issue 14).
struct BoxConfig {
    // The box's name: the Live Link subject, the take subject, the mDNS service name. "" (the
    // default) = the host name, read at start.
    std::string name;
    bool advertise = true;  // advertise the page and the remote port through Avahi (mDNS)
};

enum class TimecodeSource { Clock, Ltc };

// [timecode]: every frame's timecode (pipeline/timecode.hpp).
struct TimecodeConfig {
    int rate = 30;  // 24, 25, 30, 50 or 60 (timecode frames, whatever the camera's rate)
    // "clock": the capture timestamp mapped to the system's real-time clock (local time of
    // day), so boxes disciplined by chrony/NTP or linuxptp agree; "ltc": from LTC audio.
    TimecodeSource source = TimecodeSource::Clock;
    std::string ltc_device = "default";  // ALSA capture device carrying LTC ("hw:1", ...)
    int ltc_sample_rate = 48000;
};

// An IPv4 network "192.168.1.0/24" (a bare address is /32).
struct Ipv4Network {
    std::uint32_t address = 0;  // host order, masked
    int prefix = 32;
    [[nodiscard]] bool contains(std::uint32_t host_order_address) const {
        const std::uint32_t mask = prefix == 0 ? 0u : ~0u << (32 - prefix);
        return (host_order_address & mask) == address;
    }
};
std::optional<Ipv4Network> parseIpv4Network(std::string_view text);

// [remote]: Live Link Face's OSC remote control (/RecordStart, /Slate, ...; docs/STAGE.md).
struct RemoteConfig {
    bool enabled = true;
    std::string listen = "0.0.0.0:8000";  // UDP; the app's default port
    // Source networks allowed to send (OSC has no authentication); empty = any. Refused
    // datagrams are counted (status, /metrics).
    std::vector<Ipv4Network> allow;
    // Where answers and /AppActivated go before a controller sends /OSCSetSendTarget ("" =
    // answer the sender).
    std::string send_target;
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
    BoxConfig box;
    TimecodeConfig timecode;
    RemoteConfig remote;
};

// Parses and validates a config file. Throws ConfigError.
Config loadConfig(const std::string& path);
// Same, from text (tests); `name` is used in messages in place of the file name.
Config parseConfig(const std::string& text, const std::string& name);

// The summary `facebox check-config` prints: markers per region, groups, blendshapes.
std::string configSummary(const Config& config);

}  // namespace facebox
