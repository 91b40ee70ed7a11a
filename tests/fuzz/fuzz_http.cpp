// libFuzzer target: the HTTP request path without sockets. Bytes -> Boost.Beast's
// request_parser (the limits net/http_server.cpp sets) -> Router with every API route
// (net/api_routes.cpp) over a box of our own (FuzzBox, a BoxApi) -> Response -> the
// http::response the server would write, serialised.
//
// Invariants checked, any input:
//   - nothing throws out of Router::handle (it promises so; a throw is a crash here);
//   - every request gets exactly one answer, with a real status (100..599, a name Beast knows)
//     unless it is an upgrade to a stream, once the work the box posted back has run;
//   - a bad request the parser stops on is answered as the server does (400/413/431).
// The input may hold several requests back to back (keep-alive): each is routed in turn.
// The first byte picks the router: with a token (changes need `Authorization: Bearer
// fuzz-token`) or without one.
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http.hpp>

#include <spdlog/spdlog.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <stdlib.h>  // mkdtemp

#include "firmware-app/config/config.hpp"
#include "firmware-app/net/api_json.hpp"
#include "firmware-app/net/api_routes.hpp"
#include "firmware-app/net/box_api.hpp"
#include "firmware-app/net/router.hpp"

namespace {

using namespace facebox;
using namespace facebox::net;
namespace beast = boost::beast;

[[noreturn]] void violated(const char* what) {
    std::fprintf(stderr, "fuzz_http: invariant violated: %s\n", what);
    std::abort();
}

// A box that answers every command at once (some done, some refused, in turn).
class FuzzBox final : public BoxApi {
  public:
    explicit FuzzBox(const Config& config) {
        status_.latest = makeFrameResult(config.layout);
        status_.have_result = true;
        status_.profile = "default";
        status_.buttons = "fuzz panel";
    }
    [[nodiscard]] DaemonStatus status() const override { return status_; }
    [[nodiscard]] double cameraFps() const override { return 60.0; }
    void calibrate(CalibrationAction, CommandDone done) override { done(next()); }
    void startTake(const std::string&, CommandDone done) override { done(next()); }
    void startTake(const TakeRequest&, CommandDone done) override { done(next()); }
    void setSlate(const std::string&) override {}
    void setTakeNumber(int) override {}
    [[nodiscard]] Timecode timecodeNow() const override { return {}; }
    void stopTake(CommandDone done) override { done(next()); }
    void activateProfile(const std::string& name, CommandDone done) override {
        done(name == "default" ? CommandResult::done()
                               : CommandResult::failed(CommandError::NotFound, "no profile '" + name + "'"));
    }
    [[nodiscard]] std::vector<ProfileEntry> profiles() const override {
        return {ProfileEntry{"default", "/nonexistent/default.json", "2026-01-01T00:00:00Z", true}};
    }
    void setPreviewWanted(bool, double) override {}
    bool takePreview(std::vector<std::uint8_t>&, FrameView&, FrameResult&, std::chrono::milliseconds) override {
        return false;
    }
    void wakePreview() override {}
    std::shared_ptr<DropOldestQueue<FrameResult>> addConsumer(const std::string&, std::size_t) override {
        return nullptr;
    }

  private:
    CommandResult next() {
        static const CommandError kinds[] = {CommandError::None, CommandError::Refused,
                                             CommandError::Invalid, CommandError::NoSpace,
                                             CommandError::Unavailable, CommandError::Internal};
        const CommandError e = kinds[counter_++ % (sizeof kinds / sizeof kinds[0])];
        return e == CommandError::None ? CommandResult::done() : CommandResult::failed(e, "fuzz says no");
    }
    DaemonStatus status_;
    unsigned counter_ = 0;
};

struct World {
    std::filesystem::path dir;
    Config config;
    std::unique_ptr<FuzzBox> box;
    std::deque<std::function<void()>> loop;  // the network loop: work posted back to it
    LatencyStats latency;
    Router open{""};
    Router guarded{"fuzz-token"};
    unsigned snapshots = 0;

    World() {
        spdlog::set_level(spdlog::level::off);
        char tmpl[] = "/tmp/facebox-fuzz-http-XXXXXX";
        if (::mkdtemp(tmpl) == nullptr) violated("mkdtemp");
        dir = tmpl;
        config = loadConfig(FACEBOX_FUZZ_CONFIG);
        config.recording.dir = (dir / "takes").string();
        config.calibration.profile_dir = (dir / "profiles").string();
        box = std::make_unique<FuzzBox>(config);
        for (double ms : {0.3, 1.5, 7.0, 40.0, 900.0}) latency.add(ms);
        auto ctx = std::make_shared<ApiContext>(ApiContext{
            *box, config, [this](std::function<void()> work) { loop.push_back(std::move(work)); },
            [this](std::function<void(Jpeg)> done) {
                // No picture yet, then a (tiny, fake) one: both answers.
                if (snapshots++ % 2 == 0) {
                    done(nullptr);
                } else {
                    done(std::make_shared<const std::vector<std::uint8_t>>(
                        std::vector<std::uint8_t>{0xFF, 0xD8, 0xFF, 0xD9}));
                }
            },
            [this] {
                NetStats s;
                s.outputs.push_back({"vmc", "127.0.0.1:39539", 10, 1, "refused"});
                s.clients.push_back({"127.0.0.1:5000", 3, 1});
                s.latency = &latency;
                s.auth_required = true;
                return s;
            }});
        addApiRoutes(open, ctx);
        addApiRoutes(guarded, ctx);
    }
    ~World() {
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
    }

    // A take on the disk for the take routes to find (DELETE may have removed it).
    void ensureTake() {
        const auto take = std::filesystem::path(config.recording.dir) / "take-1";
        std::error_code ec;
        if (std::filesystem::is_directory(take, ec)) return;
        std::filesystem::create_directories(take, ec);
        std::ofstream(take / "weights.csv") << "frame,jawOpen\n0,0.5\n";
        std::ofstream(take / "take.json") << "{}\n";
    }
};

World& world() {
    static World w;
    return w;
}

bool realStatus(http::status s) {
    const unsigned code = static_cast<unsigned>(s);
    return code >= 100 && code <= 599 && http::obsolete_reason(s) != "<unknown-status>";
}

// The server's send(): the response message as it would go on the wire.
void serialise(const Response& r, unsigned version, bool keep_alive) {
    http::response<http::string_body> res(r.status, version);
    res.set(http::field::server, "facebox");
    res.set(http::field::content_type, r.content_type);
    for (const auto& [k, v] : r.headers) res.set(k, v);
    res.keep_alive(keep_alive);
    res.body() = r.file.empty() ? r.body : std::string("(file ") + r.file + ")";
    res.prepare_payload();
    std::ostringstream out;
    out << res;
    if (out.str().empty()) violated("empty response");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    World& w = world();
    if (size == 0) return 0;
    const Router& router = (data[0] & 1) != 0 ? w.guarded : w.open;
    w.ensureTake();
    beast::flat_buffer buffer;
    if (size > 1) {
        auto in = buffer.prepare(size - 1);
        std::memcpy(in.data(), data + 1, size - 1);
        buffer.commit(size - 1);
    }
    // At most a few requests per input: a keep-alive connection, pipelined.
    for (int n = 0; n < 8 && buffer.size() > 0; ++n) {
        http::request_parser<http::string_body> parser;
        parser.eager(true);
        parser.body_limit(64 * 1024);
        parser.header_limit(8 * 1024);
        beast::error_code ec;
        // As http::read does: feed what there is; the end of the input is the end of the stream.
        while (!parser.is_done()) {
            if (buffer.size() == 0) {
                parser.put_eof(ec);
                break;
            }
            const std::size_t used = parser.put(buffer.data(), ec);
            buffer.consume(used);
            if (ec == http::error::need_more) {
                ec = {};
                if (used == 0) {  // needs more than all that is left
                    parser.put_eof(ec);
                    break;
                }
                continue;
            }
            if (ec || used == 0) break;
        }
        if (ec || !parser.is_done()) {
            // The server answers a malformed request with 400 (413, 431 for the limits) and
            // closes: nothing reaches the router.
            const http::status s = ec == http::error::body_limit     ? http::status::payload_too_large
                                   : ec == http::error::header_limit ? http::status::request_header_fields_too_large
                                                                     : http::status::bad_request;
            serialise(errorResponse(s, "bad request: " + ec.message()), 11, false);
            return 0;
        }
        const Request request = parser.release();
        int answers = 0;
        Response answer;
        router.handle(request, [&](Response r) {
            ++answers;
            answer = std::move(r);
        });
        while (!w.loop.empty()) {
            auto work = std::move(w.loop.front());
            w.loop.pop_front();
            work();
        }
        if (answers != 1) violated("a request got no answer, or more than one");
        if (answer.upgrade == Upgrade::None) {
            if (!realStatus(answer.status)) violated("an answer without a real status");
            serialise(answer, request.version(), request.keep_alive());
        }
        if (!request.keep_alive()) break;
    }
    return 0;
}
