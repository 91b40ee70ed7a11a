// The network side wired together (see network.hpp).
#include "firmware-app/net/network.hpp"

#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <boost/asio.hpp>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <list>
#include <mutex>
#include <thread>

#include "firmware-app/net/api_routes.hpp"
#include "firmware-app/config/box_name.hpp"
#include "firmware-app/net/daemon_box.hpp"
#include "firmware-app/net/discovery.hpp"
#include "firmware-app/net/http_server.hpp"
#include "firmware-app/net/preview_service.hpp"
#include "firmware-app/net/router.hpp"
#include "firmware-app/net/streams.hpp"
#include "firmware-app/net/remote_control.hpp"
#include "firmware-app/net/udp_outputs.hpp"
#include "hal/clock.hpp"
#include "pipeline/error.hpp"

namespace facebox::net {

namespace asio = boost::asio;
using namespace std::chrono_literals;

namespace {

// The config with the box name resolved ([box] name, else the host name), so that everything
// the network side builds from it (the advertised name, the status) says the same.
Config withBoxName(Config config) {
    config.box.name = resolveBoxName(config.box);
    return config;
}

}  // namespace

struct NetworkService::Impl {
    Impl(BoxApi& b, const Config& c)
        : box(b),
          config(withBoxName(c)),
          router(c.http.token),
          streams(ioc, config, [this](int viewers) { preview.setViewers(viewers); }),
          outputs(ioc, config),
          preview(box, config, [this](Jpeg jpeg) {
              asio::post(ioc, [this, jpeg = std::move(jpeg)] { onJpeg(jpeg); });
          }),
          frame_event(ioc),
          remote(ioc, config, box, outputs) {}

    BoxApi& box;
    Config config;
    asio::io_context ioc{1};
    Router router;
    StreamHub streams;
    UdpOutputs outputs;
    PreviewService preview;
    std::unique_ptr<HttpServer> server;
    std::unique_ptr<Advertiser> advertiser;  // [box] advertise: mDNS through Avahi

    // Frames: the consumer queue signals the eventfd, the loop takes the newest.
    std::shared_ptr<DropOldestQueue<FrameResult>> queue;
    int frame_fd = -1;
    asio::posix::stream_descriptor frame_event;
    FrameResult frame;  // loop thread only

    mutable std::mutex latency_mutex;  // the loop adds; stats() may read from any thread
    LatencyStats latency;

    // Snapshot requests waiting for the next picture (loop thread).
    struct SnapshotWaiter {
        std::function<void(Jpeg)> done;
        std::unique_ptr<asio::steady_timer> timer;
    };
    std::list<SnapshotWaiter> snapshot_waiters;
    Jpeg last_jpeg;  // loop thread

    RemoteControl remote;  // after outputs: it adds Live Link outputs to them

    std::thread io_thread;
    std::atomic<bool> running{false};

    void armFrameWait() {
        frame_event.async_wait(asio::posix::stream_descriptor::wait_read,
                               [this](boost::system::error_code ec) {
                                   if (ec || !running) return;
                                   std::uint64_t count = 0;
                                   [[maybe_unused]] const ssize_t n = ::read(frame_fd, &count, sizeof count);
                                   // Latest wins: frames that came while the loop was busy are
                                   // skipped (their drops are the queue's to count).
                                   bool any = false;
                                   while (queue->pop(frame, 0ms)) any = true;
                                   if (any) onFrame();
                                   armFrameWait();
                               });
    }

    void onFrame() {
        const double reported = box.cameraFps();
        outputs.send(frame, reported > 0 ? reported : config.camera.fps);
        // Latency: the capture timestamp is CLOCK_MONOTONIC (kernel V4L2 / libcamera
        // timestamps, and the demo's); measured after the sends.
        const double ms = static_cast<double>(monotonicNowNs() - frame.timestamp_ns) * 1e-6;
        if (ms >= 0.0 && ms < 10'000.0) {
            std::lock_guard lock(latency_mutex);
            latency.add(ms);
        }
        streams.broadcast(frame);
    }

    void onJpeg(const Jpeg& jpeg) {
        last_jpeg = jpeg;
        streams.offerJpeg(jpeg);
        for (SnapshotWaiter& w : snapshot_waiters) {
            w.timer->cancel();
            w.done(jpeg);
        }
        snapshot_waiters.clear();
    }

    // /snapshot.jpg: the next picture the preview service renders, or after 1 s the last one.
    void snapshot(std::function<void(Jpeg)> done) {
        preview.wantSnapshot();
        auto timer = std::make_unique<asio::steady_timer>(ioc, 1s);
        auto it = snapshot_waiters.insert(snapshot_waiters.end(), SnapshotWaiter{std::move(done), nullptr});
        timer->async_wait([this, it](boost::system::error_code ec) {
            if (ec) return;  // answered by a picture (the list entry is gone)
            auto d = std::move(it->done);
            snapshot_waiters.erase(it);
            d(last_jpeg);
        });
        it->timer = std::move(timer);
    }

    NetStats snapshotStats() const {
        NetStats s;
        const HttpStats h = server->stats();
        s.http_requests = h.requests;
        s.http_errors = h.errors;
        s.http_connections = h.connections;
        s.max_clients = h.max_clients;
        s.http_refused = h.refused;
        s.accept_errors = h.accept_errors;
        const StreamStats st = streams.stats();
        s.websocket_clients = st.websocket_clients;
        s.clients = st.clients;
        s.websocket_messages = st.websocket_messages;
        s.websocket_dropped = st.websocket_dropped;
        s.outputs = outputs.stats();
        s.preview_frames = preview.frames();
        {
            std::lock_guard lock(latency_mutex);
            s.latency_p50_ms = latency.percentile(50);
            s.latency_p99_ms = latency.percentile(99);
        }
        s.latency = &latency;
        if (advertiser) s.discovery = advertiser->status();
        s.auth_required = !config.http.token.empty();
        s.remote = remote.stats();
        return s;
    }
};

namespace {

// Routes, the frame wake-up and the consumer queue: the same for either constructor.
void wire(NetworkService::Impl& s);

}  // namespace

NetworkService::NetworkService(Daemon& daemon, const Config& config)
    : own_box_(std::make_unique<DaemonBox>(daemon)),
      impl_(std::make_unique<Impl>(*own_box_, config)) {
    wire(*impl_);
}

NetworkService::NetworkService(BoxApi& box, const Config& config)
    : impl_(std::make_unique<Impl>(box, config)) {
    wire(*impl_);
}

namespace {

void wire(NetworkService::Impl& s) {
    s.server = std::make_unique<HttpServer>(s.ioc, s.config, s.router, s.streams);
    auto ctx = std::make_shared<ApiContext>(ApiContext{
        s.box, s.config, [&s](std::function<void()> work) { asio::post(s.ioc, std::move(work)); },
        [&s](std::function<void(Jpeg)> done) { s.snapshot(std::move(done)); },
        [&s] { return s.snapshotStats(); }});
    addApiRoutes(s.router, ctx);
    s.frame_fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (s.frame_fd < 0) throw Error(std::string("eventfd: ") + std::strerror(errno));
    s.frame_event.assign(s.frame_fd);
    s.queue = s.box.addConsumer("network", 2);
    s.queue->setNotifyFd(s.frame_fd);
    s.frame = makeFrameResult(s.config.layout);
    spdlog::info("http: listening on {} (port {}){}", s.config.http.listen, s.server->port(),
                 s.config.http.token.empty() ? ", no token: anyone on the network may control the box"
                                             : ", token required for changes");
}

}  // namespace

NetworkService::~NetworkService() { stop(); }

void NetworkService::start() {
    Impl& s = *impl_;
    if (s.running.exchange(true)) return;
    s.server->start();
    s.outputs.start();
    s.remote.start();
    // Published once the ports are bound, with the ports bound (a remote that could not bind
    // is not advertised); its own thread, so start() does not wait on D-Bus.
    if (s.config.box.advertise) {
        Advertisement ad = advertisementFor(s.config, s.server->port());
        const std::string remote = s.remote.stats().listen;  // "address:port", "" if not bound
        if (ad.remote_port) {
            const auto colon = remote.rfind(':');
            if (colon == std::string::npos) {
                ad.remote_port.reset();
            } else {
                ad.remote_port = static_cast<std::uint16_t>(std::stoi(remote.substr(colon + 1)));
            }
        }
        s.advertiser = std::make_unique<Advertiser>(std::move(ad));
    }
    s.armFrameWait();
    s.preview.start();
    s.io_thread = std::thread([&s] {
        pthread_setname_np(pthread_self(), "fb-net");
        for (;;) {
            try {
                s.ioc.run();
                break;
            } catch (const std::exception& e) {
                spdlog::error("network loop: {}", e.what());  // keep serving
            }
        }
    });
}

void NetworkService::stop() {
    if (!impl_) return;
    Impl& s = *impl_;
    if (!s.running.exchange(false)) return;
    s.preview.stop();
    s.queue->setNotifyFd(-1);
    // Closed on the loop, which then stops (what the closes abort is destroyed with it).
    asio::post(s.ioc, [&s] {
        s.server->stop();
        s.remote.stop();
        s.streams.closeAll();
        boost::system::error_code ec;
        s.frame_event.cancel(ec);
        s.ioc.stop();
    });
    if (s.io_thread.joinable()) {
        s.io_thread.join();
    } else {
        s.ioc.stop();
    }
    s.advertiser.reset();  // withdraws the services (after the loop: stats() reads it there)
    // I/O objects of ours go before the io_context whose services they use; the io_context
    // then destroys the pending handlers and the sessions they own.
    s.outputs.stop();
    s.server.reset();
    for (auto& w : s.snapshot_waiters) w.timer.reset();
    s.snapshot_waiters.clear();
    boost::system::error_code ec;
    s.frame_event.close(ec);  // closes frame_fd
}

std::uint16_t NetworkService::port() const { return impl_->server ? impl_->server->port() : 0; }

NetStats NetworkService::stats() const { return impl_->snapshotStats(); }

}  // namespace facebox::net
