// UDP outputs: resolve, encode, send (see udp_outputs.hpp).
#include "firmware-app/net/udp_outputs.hpp"

#include <spdlog/spdlog.h>

#include <boost/asio.hpp>
#include <mutex>
#include <optional>

#include "firmware-app/config/box_name.hpp"
#include "firmware-app/config/host_port.hpp"
#include "firmware-app/net/udp_encoders.hpp"

namespace facebox::net {

namespace asio = boost::asio;
using udp = asio::ip::udp;
using namespace std::chrono_literals;

struct UdpOutputs::Impl : std::enable_shared_from_this<UdpOutputs::Impl> {
    struct Output {
        OutputStats stats;
        std::unique_ptr<FrameEncoder> encoder;
        std::string host;
        std::uint16_t port = 0;
        std::optional<udp::endpoint> endpoint;
        std::unique_ptr<udp::socket> socket;
        std::vector<std::vector<std::uint8_t>> datagrams;
        bool livelink = false;
        bool added = false;  // by /AddLiveLinkAddress (after the config's, never resolved)
    };

    Impl(asio::io_context& i, const Config& c) : ioc(i), config(c) {
        for (OutputConfig oc : config.outputs) {
            Output o;
            o.stats.type = outputTypeName(oc.type);
            o.stats.target = oc.target;
            o.livelink = oc.type == OutputType::LiveLink;
            if (o.livelink && oc.subject.empty()) oc.subject = resolveBoxName(config.box);
            o.encoder = makeFrameEncoder(oc, config.layout);
            std::string error;
            // The config checked the address already; what it says is what we send to.
            const auto hp = parseHostPort(oc.target, HostPortRules{static_cast<std::uint16_t>(defaultPort(oc.type)), false}, error);
            if (hp) {
                o.host = hp->host;
                o.port = hp->port;
            } else {
                o.stats.last_error = error;
            }
            outputs.push_back(std::move(o));
        }
    }

    void resolve(std::size_t i) {
        auto resolver = std::make_shared<udp::resolver>(ioc);
        resolver->async_resolve(
            outputs[i].host, std::to_string(outputs[i].port),
            [self = shared_from_this(), i, resolver](boost::system::error_code ec,
                                                     const udp::resolver::results_type& results) {
                if (self->stopped) return;
                Output& out = self->outputs[i];
                if (!ec && !results.empty()) {
                    auto socket = std::make_unique<udp::socket>(self->ioc);
                    const udp::endpoint endpoint = results.begin()->endpoint();
                    socket->open(endpoint.protocol(), ec);
                    if (!ec) socket->non_blocking(true, ec);
                    if (!ec) {
                        out.endpoint = endpoint;
                        out.socket = std::move(socket);
                        spdlog::info("output {} -> {}", out.stats.type, out.stats.target);
                        return;
                    }
                }
                const std::string why = ec ? ec.message() : "no address";
                {
                    std::lock_guard lock(self->stats_mutex);
                    out.stats.last_error = why;
                }
                spdlog::warn("output {} {}: {}; retrying in 5 s", out.stats.type, out.stats.target, why);
                auto timer = std::make_shared<asio::steady_timer>(self->ioc, 5s);
                timer->async_wait([self, i, timer](boost::system::error_code te) {
                    if (!te && !self->stopped) self->resolve(i);
                });
            });
    }

    asio::io_context& ioc;
    const Config& config;
    std::vector<Output> outputs;
    std::string added_subject;
    bool livelink_streaming = true;
    mutable std::mutex stats_mutex;
    bool stopped = false;
};

UdpOutputs::UdpOutputs(asio::io_context& ioc, const Config& config)
    : impl_(std::make_shared<Impl>(ioc, config)) {}

UdpOutputs::~UdpOutputs() { stop(); }

void UdpOutputs::start() {
    // Resolved on the loop: a slow DNS never holds up the start.
    for (std::size_t i = 0; i < impl_->outputs.size(); ++i) {
        if (impl_->outputs[i].host.empty()) continue;
        asio::post(impl_->ioc, [impl = impl_, i] { impl->resolve(i); });
    }
}

void UdpOutputs::stop() {
    impl_->stopped = true;
    for (auto& o : impl_->outputs) o.socket.reset();
}

void UdpOutputs::addLiveLink(const std::string& host, std::uint16_t port,
                             const std::string& subject) {
    Impl& d = *impl_;
    boost::system::error_code ec;
    const auto address = asio::ip::make_address(host, ec);
    if (ec) return;
    const udp::endpoint endpoint(address, port);
    for (const auto& o : d.outputs) {
        if (o.added && o.endpoint == endpoint) return;  // once per address
    }
    if (!subject.empty()) d.added_subject = subject;
    OutputConfig oc;
    oc.type = OutputType::LiveLink;
    oc.target = (address.is_v6() ? "[" + host + "]" : host) + ":" + std::to_string(port);
    oc.subject = d.added_subject.empty() ? resolveBoxName(d.config.box) : d.added_subject;
    Impl::Output o;
    o.stats.type = "livelink";
    o.stats.target = oc.target + " (remote)";
    o.encoder = makeFrameEncoder(oc, d.config.layout);
    o.host = host;
    o.port = port;
    o.livelink = true;
    o.added = true;
    auto socket = std::make_unique<udp::socket>(d.ioc);
    socket->open(endpoint.protocol(), ec);
    if (!ec) socket->non_blocking(true, ec);
    if (ec) return;
    o.endpoint = endpoint;
    o.socket = std::move(socket);
    spdlog::info("output livelink -> {} (added by the remote, subject {})", oc.target, oc.subject);
    std::lock_guard lock(d.stats_mutex);
    d.outputs.push_back(std::move(o));
}

void UdpOutputs::clearAddedLiveLink() {
    Impl& d = *impl_;
    std::lock_guard lock(d.stats_mutex);
    std::erase_if(d.outputs, [](const Impl::Output& o) { return o.added; });
}

void UdpOutputs::setAddedSubject(const std::string& subject) {
    Impl& d = *impl_;
    d.added_subject = subject;
    for (auto& o : d.outputs) {
        if (!o.added) continue;
        OutputConfig oc;
        oc.type = OutputType::LiveLink;
        oc.target = o.host + ":" + std::to_string(o.port);
        oc.subject = subject.empty() ? resolveBoxName(d.config.box) : subject;
        o.encoder = makeFrameEncoder(oc, d.config.layout);
    }
}

void UdpOutputs::setLiveLinkStreaming(bool on) {
    impl_->livelink_streaming = on;
    spdlog::info("outputs: Live Link streaming {}", on ? "started" : "stopped (remote)");
}

void UdpOutputs::send(const FrameResult& frame, double fps) {
    for (auto& o : impl_->outputs) {
        if (o.livelink && !impl_->livelink_streaming) continue;
        std::uint64_t packets = 0;
        std::uint64_t errors = 0;
        std::string error;
        if (!o.socket || !o.endpoint) {
            ++errors;
            error = o.stats.last_error.empty() ? "target not resolved yet" : "";
        } else {
            o.encoder->encode(frame, fps, o.datagrams);
            for (const auto& d : o.datagrams) {
                boost::system::error_code ec;
                o.socket->send_to(asio::buffer(d), *o.endpoint, 0, ec);
                if (ec) {
                    ++errors;  // would block (buffer full), unreachable, ...: counted, never waited on
                    error = ec.message();
                } else {
                    ++packets;
                }
            }
        }
        std::lock_guard lock(impl_->stats_mutex);
        o.stats.packets += packets;
        o.stats.errors += errors;
        if (!error.empty()) o.stats.last_error = error;
    }
}

std::vector<OutputStats> UdpOutputs::stats() const {
    std::lock_guard lock(impl_->stats_mutex);
    std::vector<OutputStats> out;
    out.reserve(impl_->outputs.size());
    for (const auto& o : impl_->outputs) out.push_back(o.stats);
    return out;
}

}  // namespace facebox::net
