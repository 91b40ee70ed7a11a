// Live Link Face's OSC remote verbs (see remote_control.hpp).
#include "firmware-app/net/remote_control.hpp"

#include <arpa/inet.h>
#include <lo/lo.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <boost/asio.hpp>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "firmware-app/config/host_port.hpp"
#include "firmware-app/daemon/take_recorder.hpp"
#include "firmware-app/net/box_api.hpp"
#include "firmware-app/net/udp_outputs.hpp"
#include "pipeline/timecode.hpp"

namespace facebox::net {

namespace asio = boost::asio;
using udp = asio::ip::udp;
namespace fs = std::filesystem;

int thermalState(double celsius) {
    if (celsius < 60.0) return 0;
    if (celsius < 70.0) return 1;
    if (celsius < 80.0) return 2;
    return 3;
}

namespace {

// A battery's charge in [0, 1] from sysfs, or 1.0 on mains (no battery).
float batteryLevel() {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator("/sys/class/power_supply", ec)) {
        std::ifstream type(entry.path() / "type");
        std::string t;
        if (!(type >> t) || t != "Battery") continue;
        std::ifstream capacity(entry.path() / "capacity");
        int percent = 0;
        if (capacity >> percent) return std::clamp(percent, 0, 100) / 100.0F;
    }
    return 1.0F;
}

int thermalNow() {
    std::ifstream in("/sys/class/thermal/thermal_zone0/temp");
    long milli = 0;
    if (!(in >> milli)) return 0;
    return thermalState(static_cast<double>(milli) / 1000.0);
}

// The arguments of one message as strings / ints (Live Link Face's verbs take s, i, f).
struct Args {
    std::vector<std::string> text;  // every argument as text
    std::vector<std::optional<long>> number;
};

Args argsOf(lo_message m) {
    Args a;
    const int n = lo_message_get_argc(m);
    const char* types = lo_message_get_types(m);
    lo_arg** argv = lo_message_get_argv(m);
    for (int i = 0; i < n; ++i) {
        switch (types[i]) {
            case 's':
            case 'S':
                a.text.emplace_back(&argv[i]->s);
                a.number.emplace_back(std::nullopt);
                break;
            case 'i':
                a.text.push_back(std::to_string(argv[i]->i));
                a.number.emplace_back(argv[i]->i);
                break;
            case 'h':
                a.text.push_back(std::to_string(argv[i]->h));
                a.number.emplace_back(static_cast<long>(argv[i]->h));
                break;
            case 'f':
                a.text.push_back(std::to_string(argv[i]->f));
                a.number.emplace_back(static_cast<long>(argv[i]->f));
                break;
            default:
                a.text.emplace_back();
                a.number.emplace_back(std::nullopt);
        }
    }
    return a;
}

std::optional<long> numberOf(const Args& a, std::size_t i) {
    if (i >= a.text.size()) return std::nullopt;
    if (a.number[i]) return a.number[i];
    char* end = nullptr;
    const long v = std::strtol(a.text[i].c_str(), &end, 10);
    if (end == a.text[i].c_str() || *end != '\0') return std::nullopt;
    return v;
}

}  // namespace

struct RemoteControl::Impl : std::enable_shared_from_this<RemoteControl::Impl> {
    Impl(asio::io_context& i, const Config& c, BoxApi& b, UdpOutputs& o)
        : ioc(i), config(c), box(b), outputs(o), socket(i) {}

    asio::io_context& ioc;
    const Config& config;
    BoxApi& box;
    UdpOutputs& outputs;
    udp::socket socket;
    udp::endpoint sender;
    std::array<char, 65536> buffer{};
    std::optional<udp::endpoint> send_target;  // loop thread
    std::string subject;                       // /LiveLinkSubject ("" = the box name)
    bool stopped = false;

    mutable std::mutex stats_mutex;
    RemoteStats stats;

    // /Transport: one thread a file, at most kMaxTransfers at once; a finished one is joined
    // at the next request (or at stop), so a box that sends takes all day keeps no threads.
    static constexpr std::size_t kMaxTransfers = 4;
    static constexpr int kTransferTimeoutSeconds = 10;
    struct Transfer {
        std::thread thread;
        std::shared_ptr<std::atomic<bool>> done;
    };
    mutable std::mutex transfers_mutex;
    std::vector<Transfer> transfers;
    // The running ones, after joining those that have finished (transfers_mutex held).
    std::size_t reapTransfers() {
        for (auto it = transfers.begin(); it != transfers.end();) {
            if (it->done->load()) {
                it->thread.join();
                it = transfers.erase(it);
            } else {
                ++it;
            }
        }
        return transfers.size();
    }

    void receive() {
        socket.async_receive_from(
            asio::buffer(buffer), sender,
            [self = shared_from_this()](boost::system::error_code ec, std::size_t n) {
                if (self->stopped || ec == asio::error::operation_aborted) return;
                if (!ec) self->handle(n);
                self->receive();
            });
    }

    bool allowed(const udp::endpoint& from) const {
        if (config.remote.allow.empty()) return true;
        if (!from.address().is_v4()) return false;
        const std::uint32_t a = from.address().to_v4().to_uint();
        return std::any_of(config.remote.allow.begin(), config.remote.allow.end(),
                           [&](const Ipv4Network& net) { return net.contains(a); });
    }

    void count(std::uint64_t RemoteStats::*field) {
        std::lock_guard lock(stats_mutex);
        ++(stats.*field);
    }

    void handle(std::size_t n) {
        if (!allowed(sender)) {
            count(&RemoteStats::refused);
            return;
        }
        int result = 0;
        lo_message m = lo_message_deserialise(buffer.data(), n, &result);
        if (m == nullptr) {
            // A bundle: its messages one by one (a controller may bundle its verbs).
            if (n >= 16 && std::memcmp(buffer.data(), "#bundle", 8) == 0) {
                handleBundle(n);
            } else {
                count(&RemoteStats::bad);
            }
            return;
        }
        const char* path = lo_get_path(buffer.data(), static_cast<ssize_t>(n));
        verb(path != nullptr ? path : "", argsOf(m));
        lo_message_free(m);
    }

    void handleBundle(std::size_t n) {
        std::size_t at = 16;  // "#bundle\0" + timetag
        const auto* p = reinterpret_cast<const std::uint8_t*>(buffer.data());
        while (at + 4 <= n) {
            const std::uint32_t size = (std::uint32_t{p[at]} << 24) | (std::uint32_t{p[at + 1]} << 16) |
                                       (std::uint32_t{p[at + 2]} << 8) | p[at + 3];
            at += 4;
            if (size == 0 || at + size > n) break;
            int result = 0;
            lo_message m = lo_message_deserialise(buffer.data() + at, size, &result);
            if (m != nullptr) {
                const char* path = lo_get_path(buffer.data() + at, size);
                verb(path != nullptr ? path : "", argsOf(m));
                lo_message_free(m);
            } else {
                count(&RemoteStats::bad);
            }
            at += size;
        }
    }

    // Builds an OSC message with liblo and sends it to the send target (or the sender).
    void answer(const char* path, lo_message m, std::optional<udp::endpoint> to = std::nullopt) {
        const udp::endpoint target = to ? *to : (send_target ? *send_target : sender);
        std::size_t size = 0;
        void* bytes = lo_message_serialise(m, path, nullptr, &size);
        lo_message_free(m);
        if (bytes == nullptr) return;
        boost::system::error_code ec;
        socket.send_to(asio::buffer(bytes, size), target, 0, ec);
        std::free(bytes);
        if (ec) spdlog::warn("remote: answer {} to {}: {}", path, target.address().to_string(), ec.message());
    }

    void answerEmpty(const char* path) { answer(path, lo_message_new()); }

    std::optional<udp::endpoint> endpointOf(const std::string& ip, long port) const {
        boost::system::error_code ec;
        const auto address = asio::ip::make_address(ip, ec);
        if (ec || port <= 0 || port > 65535) return std::nullopt;
        return udp::endpoint(address, static_cast<std::uint16_t>(port));
    }

    void bad(const std::string& path, const std::string& why) {
        count(&RemoteStats::bad);
        spdlog::warn("remote: {} from {}: {}", path, sender.address().to_string(), why);
    }

    void verb(const std::string& path, const Args& a) {
        count(&RemoteStats::received);
        if (path == "/OSCSetSendTarget") {
            const auto port = numberOf(a, 1);
            auto target = a.text.empty() || !port ? std::nullopt : endpointOf(a.text[0], *port);
            if (!target) return bad(path, "expected ip port");
            send_target = target;
            {
                std::lock_guard lock(stats_mutex);
                stats.send_target = target->address().to_string() + ":" + std::to_string(*port);
            }
            answerEmpty("/OSCSetSendTargetConfirm");
        } else if (path == "/AddLiveLinkAddress") {
            const auto port = numberOf(a, 1);
            if (a.text.empty() || !port || !endpointOf(a.text[0], *port)) {
                return bad(path, "expected ip port");
            }
            outputs.addLiveLink(a.text[0], static_cast<std::uint16_t>(*port), subject);
            std::lock_guard lock(stats_mutex);
            ++stats.livelink_addresses;
        } else if (path == "/ClearAllLiveLinkAddresses") {
            outputs.clearAddedLiveLink();
            std::lock_guard lock(stats_mutex);
            stats.livelink_addresses = 0;
        } else if (path == "/LiveLinkSubject") {
            if (a.text.empty() || a.text[0].empty() || a.text[0].size() > 128) {
                return bad(path, "expected a name");
            }
            subject = a.text[0];
            outputs.setAddedSubject(subject);
        } else if (path == "/LiveLinkStreamStart") {
            outputs.setLiveLinkStreaming(true);
        } else if (path == "/LiveLinkStreamStop") {
            outputs.setLiveLinkStreaming(false);
        } else if (path == "/Slate") {
            if (a.text.empty() || a.text[0].empty()) return bad(path, "expected a name");
            box.setSlate(a.text[0]);
        } else if (path == "/Take") {
            const auto n = numberOf(a, 0);
            if (!n || *n < 0) return bad(path, "expected a take number");
            box.setTakeNumber(static_cast<int>(*n));
        } else if (path == "/RecordStart") {
            TakeRequest request;
            if (!a.text.empty()) request.slate = a.text[0];
            if (const auto n = numberOf(a, 1)) request.take = static_cast<int>(*n);
            const std::string tc = formatTimecodeMillis(box.timecodeNow());
            const auto to = send_target ? *send_target : sender;
            box.startTake(request, [self = shared_from_this(), tc, to](const CommandResult& r) {
                asio::post(self->ioc, [self, tc, to, r] {
                    if (!r.ok()) {
                        spdlog::warn("remote: /RecordStart refused: {}", r.message);
                        return;
                    }
                    lo_message m = lo_message_new();
                    lo_message_add_string(m, tc.c_str());
                    self->answer("/RecordStartConfirm", m, to);
                });
            });
        } else if (path == "/RecordStop") {
            const auto to = send_target ? *send_target : sender;
            box.stopTake([self = shared_from_this(), to](const CommandResult& r) {
                asio::post(self->ioc, [self, to, r] {
                    if (!r.ok()) {
                        spdlog::warn("remote: /RecordStop refused: {}", r.message);
                        return;
                    }
                    const TakeInfo take = self->box.status().take.current;
                    const std::string csv =
                        take.livelink_csv.empty() ? "" : take.path + "/" + take.livelink_csv;
                    const std::string mov = take.video.empty() ? "" : take.path + "/" + take.video;
                    lo_message m = lo_message_new();
                    lo_message_add_string(m, formatTimecodeMillis(self->box.timecodeNow()).c_str());
                    lo_message_add_string(m, csv.c_str());
                    lo_message_add_string(m, mov.c_str());
                    self->answer("/RecordStopConfirm", m, to);
                });
            });
        } else if (path == "/Transport") {
            if (a.text.size() < 2) return bad(path, "expected ip:port path");
            transport(a.text[0], a.text[1]);
        } else if (path == "/BatteryQuery") {
            lo_message m = lo_message_new();
            lo_message_add_float(m, batteryLevel());
            answer("/Battery", m);
        } else if (path == "/ThermalsQuery") {
            lo_message m = lo_message_new();
            lo_message_add_int32(m, thermalNow());
            answer("/Thermals", m);
        } else if (path == "/VideoDisplayOn" || path == "/VideoDisplayOff") {
            // Accepted: the box has no screen to show the video on.
        } else {
            bad(path, "unknown verb");
        }
    }

    // Sends a take's file to ip:port over TCP: a big-endian int32 size, then the bytes, as the
    // app does. Only files under recording.dir (the paths /RecordStopConfirm gave).
    void transport(const std::string& where, const std::string& file) {
        std::error_code fec;
        const fs::path root = fs::weakly_canonical(config.recording.dir, fec);
        const fs::path p = fs::weakly_canonical(file, fec);
        const auto rel = p.lexically_relative(root);
        if (fec || rel.empty() || *rel.begin() == ".." || !fs::is_regular_file(p, fec)) {
            return bad("/Transport", "not a take's file: " + file);
        }
        std::string err;
        const auto hp = parseHostPort(where, HostPortRules{}, err);
        if (!hp) return bad("/Transport", "bad address " + where + ": " + err);
        const auto size = fs::file_size(p, fec);
        if (fec || size > 0x7fffffffULL) return bad("/Transport", "file too large for the protocol");
        std::lock_guard lock(transfers_mutex);
        if (reapTransfers() >= kMaxTransfers) {
            return bad("/Transport", std::to_string(kMaxTransfers) +
                                         " transfers are running already; ask again when one ends");
        }
        auto done = std::make_shared<std::atomic<bool>>(false);
        // Its own thread: a slow receiver never holds the network loop.
        std::thread t([host = hp->host, port = hp->port, p, size, done] {
            struct Done {
                std::atomic<bool>& flag;
                ~Done() { flag = true; }
            } mark{*done};
            try {
                asio::io_context io;
                asio::ip::tcp::socket s(io);
                asio::ip::tcp::resolver resolver(io);
                // A receiver that does not answer or stops reading fails the transfer after
                // kTransferTimeoutSeconds instead of holding its thread (and the box's stop)
                // forever: SO_SNDTIMEO bounds connect() and each send() on Linux. Plain
                // connect()/send() on the socket, since asio's blocking calls wait out a
                // timeout and try again.
                std::string why = "cannot resolve " + host;
                bool connected = false;
                for (const auto& entry : resolver.resolve(host, std::to_string(port))) {
                    boost::system::error_code ec;
                    s.close(ec);
                    s.open(entry.endpoint().protocol(), ec);
                    if (ec) continue;
                    const timeval tv{kTransferTimeoutSeconds, 0};
                    ::setsockopt(s.native_handle(), SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
                    if (::connect(s.native_handle(), entry.endpoint().data(),
                                  static_cast<socklen_t>(entry.endpoint().size())) == 0) {
                        connected = true;
                        break;
                    }
                    why = errno == EINPROGRESS ? "no answer in " +
                                                     std::to_string(kTransferTimeoutSeconds) + " s"
                                               : std::strerror(errno);
                }
                if (!connected) throw std::runtime_error(why);
                const auto sendAll = [fd = s.native_handle()](const char* data, std::size_t len) {
                    while (len > 0) {
                        const ssize_t k = ::send(fd, data, len, MSG_NOSIGNAL);
                        if (k < 0 && errno == EINTR) continue;
                        if (k < 0) {
                            throw std::runtime_error(
                                errno == EAGAIN || errno == EWOULDBLOCK
                                    ? "the receiver stopped reading for " +
                                          std::to_string(kTransferTimeoutSeconds) + " s"
                                    : std::string(std::strerror(errno)));
                        }
                        data += k;
                        len -= static_cast<std::size_t>(k);
                    }
                };
                const std::uint32_t n = htonl(static_cast<std::uint32_t>(size));
                sendAll(reinterpret_cast<const char*>(&n), 4);
                std::ifstream in(p, std::ios::binary);
                std::vector<char> block(1 << 16);
                while (in) {
                    in.read(block.data(), static_cast<std::streamsize>(block.size()));
                    const auto got = static_cast<std::size_t>(in.gcount());
                    if (got == 0) break;
                    sendAll(block.data(), got);
                }
                spdlog::info("remote: sent {} ({} bytes) to {}:{}", p.string(), size, host, port);
            } catch (const std::exception& e) {
                spdlog::warn("remote: /Transport of {} to {}:{} failed: {}", p.string(), host, port,
                             e.what());
            }
        });
        transfers.push_back(Transfer{std::move(t), std::move(done)});
    }
};

RemoteControl::RemoteControl(asio::io_context& ioc, const Config& config, BoxApi& box,
                             UdpOutputs& outputs)
    : impl_(std::make_shared<Impl>(ioc, config, box, outputs)) {
    impl_->stats.enabled = config.remote.enabled;
}

RemoteControl::~RemoteControl() { stop(); }

void RemoteControl::start() {
    Impl& d = *impl_;
    if (!d.config.remote.enabled) return;
    std::string error;
    const auto hp = parseHostPort(d.config.remote.listen, HostPortRules{8000, true}, error);
    boost::system::error_code ec;
    if (hp) {
        const auto address = asio::ip::make_address(hp->host, ec);
        if (!ec) {
            const udp::endpoint at(address, hp->port);
            d.socket.open(at.protocol(), ec);
            // Several boxes on one host (tests, a rehearsal laptop) all hear a broadcast verb.
            if (!ec) d.socket.set_option(asio::socket_base::reuse_address(true), ec);
            if (!ec) d.socket.set_option(asio::socket_base::broadcast(true), ec);
            if (!ec) d.socket.bind(at, ec);
        }
        if (ec) error = ec.message();
    }
    if (!error.empty()) {
        boost::system::error_code ignored;
        d.socket.close(ignored);
        spdlog::warn("remote: cannot listen on {}: {}; the box works on without remote control",
                     d.config.remote.listen, error);
        std::lock_guard lock(d.stats_mutex);
        d.stats.error = error;
        return;
    }
    {
        std::lock_guard lock(d.stats_mutex);
        d.stats.listen = d.socket.local_endpoint(ec).address().to_string() + ":" +
                         std::to_string(d.socket.local_endpoint(ec).port());
    }
    spdlog::info("remote: Live Link Face OSC verbs on udp {}", d.stats.listen);
    asio::post(d.ioc, [impl = impl_] {
        impl->receive();
        if (!impl->config.remote.send_target.empty()) {
            std::string err;
            const auto t = parseHostPort(impl->config.remote.send_target, HostPortRules{8000, false}, err);
            boost::system::error_code e;
            const auto addr = t ? asio::ip::make_address(t->host, e) : asio::ip::address();
            if (t && !e) {
                impl->send_target = udp::endpoint(addr, t->port);
                std::lock_guard lock(impl->stats_mutex);
                impl->stats.send_target = impl->config.remote.send_target;
            }
            if (impl->send_target) impl->answerEmpty("/AppActivated");
        }
    });
}

void RemoteControl::stop() {
    impl_->stopped = true;
    boost::system::error_code ec;
    impl_->socket.close(ec);
    std::vector<Impl::Transfer> transfers;
    {
        std::lock_guard lock(impl_->transfers_mutex);
        transfers.swap(impl_->transfers);
    }
    for (auto& t : transfers) {
        if (t.thread.joinable()) t.thread.join();
    }
}

std::uint16_t RemoteControl::port() const {
    boost::system::error_code ec;
    const auto ep = impl_->socket.local_endpoint(ec);
    return ec ? 0 : ep.port();
}

RemoteStats RemoteControl::stats() const {
    RemoteStats s;
    {
        std::lock_guard lock(impl_->stats_mutex);
        s = impl_->stats;
    }
    std::lock_guard lock(impl_->transfers_mutex);
    for (const auto& t : impl_->transfers) s.transfers += t.done->load() ? 0 : 1;
    return s;
}

}  // namespace facebox::net
