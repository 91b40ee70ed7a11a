// The API's routes (see api_routes.hpp, docs/API.md).
#include "firmware-app/net/api_routes.hpp"

#include <spdlog/spdlog.h>

#include <boost/beast/websocket/rfc6455.hpp>
#include <filesystem>

#include "firmware-app/storage/takes.hpp"
#include "web/web_assets.hpp"

namespace facebox::net {

namespace websocket = boost::beast::websocket;
using nlohmann::json;

namespace {

bool validTakeId(const std::string& id) {
    static const std::regex re("^[A-Za-z0-9][A-Za-z0-9._-]*$");
    return id.size() < 200 && std::regex_match(id, re) && id.find("..") == std::string::npos;
}

// A take name the operator typed: printable, short (it names a folder and a file).
bool validTakeName(const std::string& name) {
    return name.size() <= 128 && std::none_of(name.begin(), name.end(), [](char c) {
               const auto u = static_cast<unsigned char>(c);
               return u < 0x20 || u == 0x7f;
           });
}

// `done` for a command: its answer is posted back onto the loop, then `answer` builds the
// response (a command not done is its error kind's status with the message).
CommandDone onLoop(const std::shared_ptr<const ApiContext>& ctx, Reply reply,
                   std::function<Response()> answer) {
    return [ctx, reply = std::move(reply), answer = std::move(answer)](const CommandResult& r) {
        ctx->on_loop([reply, answer, r] {
            reply(r.ok() ? answer() : commandErrorResponse(r));
        });
    };
}

}  // namespace

void addApiRoutes(Router& router, std::shared_ptr<const ApiContext> context) {
    const auto ctx = std::move(context);
    using http::verb;
    router.add(verb::get, "^/api/status$", Access::Read, [ctx](const Request&, const std::smatch&, Reply reply) {
        reply(jsonResponse(statusJson(ctx->box.status(), ctx->config, ctx->stats())));
    });
    router.add(verb::get, "^/api/weights$", Access::Read, [ctx](const Request&, const std::smatch&, Reply reply) {
        reply(jsonResponse(weightsJson(ctx->box.status().latest, ctx->config.layout)));
    });
    router.add(verb::get, "^/metrics$", Access::Read, [ctx](const Request&, const std::smatch&, Reply reply) {
        Response r;
        r.content_type = "text/plain; version=0.0.4; charset=utf-8";
        r.body = metricsText(ctx->box.status(), ctx->config, ctx->stats());
        reply(std::move(r));
    });
    router.add(verb::get, "^/snapshot\\.jpg$", Access::Read, [ctx](const Request&, const std::smatch&, Reply reply) {
        ctx->snapshot([reply](Jpeg image) {
            if (!image) {
                reply(errorResponse(http::status::service_unavailable, "no preview yet"));
                return;
            }
            Response r;
            r.content_type = "image/jpeg";
            r.body.assign(image->begin(), image->end());
            reply(std::move(r));
        });
    });
    // The streams go through the same table and the same access rule as everything else.
    router.add(verb::get, "^/api/stream$", Access::Read, [](const Request& req, const std::smatch&, Reply reply) {
        if (!websocket::is_upgrade(req)) {
            reply(errorResponse(http::status::upgrade_required,
                                "/api/stream is a WebSocket: connect with ws://"));
            return;
        }
        Response r;
        r.upgrade = Upgrade::WebSocket;
        reply(std::move(r));
    });
    router.add(verb::get, "^/preview\\.mjpeg$", Access::Read, [](const Request&, const std::smatch&, Reply reply) {
        Response r;
        r.upgrade = Upgrade::Mjpeg;
        reply(std::move(r));
    });
    router.add(verb::post, "^/api/calibration/(rest|pose|back|reset)$", Access::Change,
               [ctx](const Request&, const std::smatch& m, Reply reply) {
                   const std::string a = m[1];
                   const CalibrationAction action = a == "rest"   ? CalibrationAction::Rest
                                                    : a == "pose" ? CalibrationAction::Pose
                                                    : a == "back" ? CalibrationAction::Back
                                                                  : CalibrationAction::Reset;
                   ctx->box.calibrate(action, onLoop(ctx, reply, [ctx] {
                       return jsonResponse(json{
                           {"ok", true},
                           {"calibration", calibrationJson(ctx->box.status().calibration,
                                                           ctx->config.calibration.capture_frames)}});
                   }));
               });
    router.add(verb::post, "^/api/takes/start$", Access::Change, [ctx](const Request& req, const std::smatch&, Reply reply) {
        std::string name;
        if (!req.body().empty()) {
            const json body = json::parse(req.body(), nullptr, false);
            if (body.is_discarded() || !body.is_object()) {
                reply(errorResponse(http::status::bad_request, "bad JSON: expected {\"name\": \"...\"}"));
                return;
            }
            if (body.contains("name")) {
                if (!body["name"].is_string()) {
                    reply(errorResponse(http::status::bad_request, "\"name\" must be a string"));
                    return;
                }
                name = body["name"].get<std::string>();
            }
        }
        if (!validTakeName(name)) {
            reply(errorResponse(http::status::bad_request,
                                "\"name\": at most 128 bytes, no control characters"));
            return;
        }
        ctx->box.startTake(name, onLoop(ctx, reply, [ctx] {
            return jsonResponse(json{{"ok", true}, {"take", takeJson(ctx->box.status().take.current)}});
        }));
    });
    router.add(verb::post, "^/api/takes/stop$", Access::Change, [ctx](const Request&, const std::smatch&, Reply reply) {
        ctx->box.stopTake(onLoop(ctx, reply, [ctx] {
            return jsonResponse(json{{"ok", true}, {"take", takeJson(ctx->box.status().take.current)}});
        }));
    });
    router.add(verb::get, "^/api/takes$", Access::Read, [ctx](const Request&, const std::smatch&, Reply reply) {
        json list = json::array();
        for (const TakeInfo& t : listTakes(ctx->config.recording.dir)) list.push_back(takeJson(t));
        reply(jsonResponse(list));
    });
    router.add(verb::get, "^/api/takes/([^/]+)/(weights\\.csv|markers\\.csv|take\\.json)$", Access::Read,
               [ctx](const Request&, const std::smatch& m, Reply reply) {
                   const std::string id = m[1];
                   const std::string file = m[2];
                   if (!validTakeId(id)) {
                       reply(errorResponse(http::status::not_found, "no take '" + id + "'"));
                       return;
                   }
                   const auto path = std::filesystem::path(ctx->config.recording.dir) / id / file;
                   std::error_code ec;
                   if (!std::filesystem::is_regular_file(path, ec)) {
                       reply(errorResponse(http::status::not_found, "no take '" + id + "'"));
                       return;
                   }
                   Response r;
                   r.file = path.string();
                   r.content_type = file.ends_with(".csv") ? "text/csv; charset=utf-8" : "application/json";
                   r.headers.emplace_back("Content-Disposition",
                                          "attachment; filename=\"" + id + "-" + file + "\"");
                   reply(std::move(r));
               });
    router.add(verb::delete_, "^/api/takes/([^/]+)$", Access::Change, [ctx](const Request&, const std::smatch& m, Reply reply) {
        const std::string id = m[1];
        std::error_code ec;
        const auto dir = std::filesystem::path(ctx->config.recording.dir) / id;
        if (!validTakeId(id) || !std::filesystem::is_directory(dir, ec)) {
            reply(errorResponse(http::status::not_found, "no take '" + id + "'"));
            return;
        }
        const DaemonStatus s = ctx->box.status();
        if (s.take.recording && s.take.current.id == id) {
            reply(errorResponse(http::status::conflict, "take '" + id + "' is recording: stop it first"));
            return;
        }
        std::filesystem::remove_all(dir, ec);
        if (ec) {
            reply(errorResponse(http::status::internal_server_error, ec.message()));
            return;
        }
        spdlog::info("take {} deleted over HTTP", id);
        reply(jsonResponse(json{{"ok", true}}));
    });
    router.add(verb::get, "^/api/profiles$", Access::Read, [ctx](const Request&, const std::smatch&, Reply reply) {
        json list = json::array();
        for (const ProfileEntry& p : ctx->box.profiles()) {
            list.push_back({{"name", p.name}, {"created_utc", p.created_utc}, {"active", p.active}});
        }
        reply(jsonResponse(list));
    });
    router.add(verb::post, "^/api/profiles/([^/]+)/activate$", Access::Change,
               [ctx](const Request&, const std::smatch& m, Reply reply) {
                   ctx->box.activateProfile(m[1], onLoop(ctx, reply, [] { return jsonResponse(json{{"ok", true}}); }));
               });
    // Static files only from the set embedded at build time: no file system, no traversal.
    router.setFallback([](const std::string& path, Response& out) {
        const web::Asset* asset = web::findAsset(path);
        if (asset == nullptr) return false;
        out.content_type = std::string(asset->content_type);
        out.body = std::string(asset->body);
        return true;
    });
}

}  // namespace facebox::net
