// Identity on the network (issue 14, item 6): the box advertises itself through the system's
// Avahi daemon (mDNS / DNS-SD, libavahi-client over D-Bus), and `facebox discover` finds boxes.
//
//   _http._tcp               the status page and the API, on the bound HTTP port, with the
//                            subtype _facebox._sub._http._tcp so a browser can tell facebox
//                            boxes from every other web server on the network
//   _osc._udp                the Live Link Face remote port, when [remote] is enabled
// Both carry the same TXT records: txtvers, name, version, outputs, remote, path.
//
// Threading: the Advertiser owns an AvahiThreadedPoll, whose thread ("fb-avahi") runs every
// Avahi callback; nothing else touches the Avahi objects, except status(), which only reads a
// copy under a mutex. It never calls into the daemon, so neither the pipeline nor the network
// loop ever waits on Avahi. No avahi-daemon (or no D-Bus system bus) is not an error: a warning
// once, and the box is advertised as soon as the daemon (re)appears.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "firmware-app/config/config.hpp"

namespace facebox::net {

inline constexpr const char* kHttpServiceType = "_http._tcp";
inline constexpr const char* kFaceboxSubtype = "_facebox._sub._http._tcp";
inline constexpr const char* kOscServiceType = "_osc._udp";

// What the box says about itself.
struct Advertisement {
    std::string name;  // the box name (config.box.name, resolved); the service name unless taken
    std::uint16_t http_port = 0;
    std::string http_host;  // the address the HTTP server listens on ("0.0.0.0", "127.0.0.1")
    std::string http_path = "/";
    std::optional<std::uint16_t> remote_port;  // _osc._udp is published when set
    std::string remote_host;
    std::string version;               // the project version
    std::vector<std::string> outputs;  // output types, each once: "livelink", "vmc"
};

// From the config (box name already resolved) and the bound HTTP port.
Advertisement advertisementFor(const Config& config, std::uint16_t http_port);
// The TXT records, "key=value" each.
std::vector<std::string> txtRecords(const Advertisement& ad);
// A name cut to one DNS label (63 bytes) without splitting a UTF-8 character.
std::string serviceName(const std::string& name);
// The version facebox was built as (CMake's project version).
const char* faceboxVersion();

struct DiscoveryStatus {
    // off: [box] advertise = false; waiting: no avahi-daemon yet; registering: published, not
    // yet confirmed unique; advertised: on the network; failed: Avahi refused (see warning).
    std::string state = "off";
    std::string name;     // the service name in use (after collisions: "actor-a #2")
    std::string warning;  // why it is not advertised, "" when it is
};

class Advertiser {
  public:
    // Starts the Avahi thread and publishes as soon as there is a daemon.
    explicit Advertiser(Advertisement ad);
    ~Advertiser();  // withdraws the services
    Advertiser(const Advertiser&) = delete;
    Advertiser& operator=(const Advertiser&) = delete;

    [[nodiscard]] DiscoveryStatus status() const;  // thread-safe

    struct Impl;

  private:
    std::unique_ptr<Impl> impl_;
};

// One box as `facebox discover` finds it.
struct DiscoveredBox {
    std::string service;                 // the service instance name
    std::string name;                    // TXT name (the box name), else the service name
    std::string host;                    // mDNS host name ("stage-pi.local")
    std::string address;                 // the preferred address: IPv4 first
    std::vector<std::string> addresses;  // every address it answered on
    std::uint16_t port = 0;              // HTTP
    std::string interface;               // where it was seen ("eth0")
    std::map<std::string, std::string> txt;
};

// Browses the network for facebox boxes for `timeout`, resolving each. Throws facebox::Error
// when there is no avahi-daemon (or no D-Bus system bus) to browse with. Sorted by name.
std::vector<DiscoveredBox> discoverBoxes(std::chrono::milliseconds timeout);

}  // namespace facebox::net
