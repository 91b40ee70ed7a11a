// `facebox discover [--timeout SECONDS] [--json]`: the facebox boxes on the network, found
// through the system's avahi-daemon (net/discovery.hpp: the _facebox._sub._http._tcp subtype,
// each resolved). One line per box; finding none is not an error (exit 0). No avahi-daemon is
// one: exit 1 with a message that says so.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/net/discovery.hpp"

namespace facebox {
namespace {

struct DiscoverArgs {
    double timeout_s = 2.0;
    bool json = false;
};

std::string txtValue(const net::DiscoveredBox& box, const std::string& key) {
    const auto it = box.txt.find(key);
    return it == box.txt.end() ? "" : it->second;
}

std::string hostPort(const std::string& address, std::uint16_t port) {
    return (address.find(':') != std::string::npos ? "[" + address + "]" : address) + ":" +
           std::to_string(port);
}

std::string url(const net::DiscoveredBox& box) {
    std::string path = txtValue(box, "path");
    if (path.empty() || path.front() != '/') path = "/" + path;
    return "http://" + hostPort(box.address, box.port) + path;
}

nlohmann::json boxJson(const net::DiscoveredBox& box) {
    nlohmann::json outputs = nlohmann::json::array();
    const std::string list = txtValue(box, "outputs");
    for (std::size_t start = 0; start < list.size();) {
        const std::size_t end = std::min(list.find(',', start), list.size());
        if (end > start) outputs.push_back(list.substr(start, end - start));
        start = end + 1;
    }
    nlohmann::json remote = nullptr;
    const std::string r = txtValue(box, "remote");
    if (!r.empty() && r.find_first_not_of("0123456789") == std::string::npos && r.size() <= 5) {
        remote = std::stoi(r);
    }
    return {{"name", box.name},
            {"service", box.service},
            {"host", box.host},
            {"address", box.address},
            {"addresses", box.addresses},
            {"port", box.port},
            {"interface", box.interface},
            {"version", txtValue(box, "version")},
            {"outputs", outputs},
            {"remote_port", remote},
            {"url", url(box)},
            {"txt", box.txt}};
}

void printTable(const std::vector<net::DiscoveredBox>& boxes, double timeout_s) {
    if (boxes.empty()) {
        std::printf("no facebox boxes found (browsed for %g s)\n", timeout_s);
        return;
    }
    std::size_t name_w = 4, addr_w = 7;
    for (const auto& b : boxes) {
        name_w = std::max(name_w, b.name.size());
        addr_w = std::max(addr_w, hostPort(b.address, b.port).size());
    }
    std::printf("%-*s  %-*s  %-8s  %-16s  %s\n", static_cast<int>(name_w), "NAME",
                static_cast<int>(addr_w), "ADDRESS", "VERSION", "OUTPUTS", "REMOTE");
    for (const auto& b : boxes) {
        std::string outputs = txtValue(b, "outputs");
        std::string remote = txtValue(b, "remote");
        std::string line_end = remote.empty() ? "off" : remote;
        // A service renamed on a collision says so: the box name is not unique.
        if (b.service != b.name) line_end += "  (advertised as \"" + b.service + "\")";
        std::printf("%-*s  %-*s  %-8s  %-16s  %s\n", static_cast<int>(name_w), b.name.c_str(),
                    static_cast<int>(addr_w), hostPort(b.address, b.port).c_str(),
                    txtValue(b, "version").c_str(), outputs.empty() ? "-" : outputs.c_str(),
                    line_end.c_str());
    }
}

}  // namespace

void addDiscoverCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<DiscoverArgs>();
    CLI::App* cmd = app.add_subcommand(
        "discover",
        "Lists the facebox boxes on the network (mDNS through avahi-daemon): name, address:port "
        "of the status page, version, outputs and the Live Link Face remote port.");
    cmd->add_option("--timeout", args->timeout_s, "seconds to listen for answers (default 2)")
        ->check(CLI::Range(0.1, 3600.0));
    cmd->add_flag("--json", args->json,
                  "print {\"boxes\": [{\"name\", \"address\", \"port\", \"version\", "
                  "\"outputs\", \"remote_port\", \"url\", ...}]}");
    cmd->callback([args, &exit_code] {
        const auto boxes = net::discoverBoxes(
            std::chrono::milliseconds(static_cast<long>(args->timeout_s * 1000.0)));
        if (args->json) {
            nlohmann::json list = nlohmann::json::array();
            for (const auto& b : boxes) list.push_back(boxJson(b));
            std::printf("%s\n", nlohmann::json{{"boxes", list}}.dump(2).c_str());
        } else {
            printTable(boxes, args->timeout_s);
        }
        exit_code = kExitOk;
    });
}

}  // namespace facebox
