// Advertising and browsing through Avahi (see discovery.hpp).
#include "firmware-app/net/discovery.hpp"

#include <avahi-client/client.h>
#include <avahi-client/lookup.h>
#include <avahi-client/publish.h>
#include <avahi-common/alternative.h>
#include <avahi-common/error.h>
#include <avahi-common/malloc.h>
#include <avahi-common/simple-watch.h>
#include <avahi-common/strlst.h>
#include <avahi-common/thread-watch.h>
#include <avahi-common/timeval.h>
#include <net/if.h>
#include <pthread.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <mutex>

#include "firmware-app/config/host_port.hpp"
#include "pipeline/error.hpp"

#ifndef FACEBOX_VERSION
#define FACEBOX_VERSION "unknown"
#endif

namespace facebox::net {
namespace {

constexpr unsigned kRetryMs = 5000;  // a new client while there is no D-Bus system bus
constexpr const char* kNoDaemon =
    "avahi-daemon is not running: the box is not discoverable; it works on, and advertises "
    "itself when avahi-daemon starts";

// An owned AvahiStringList, in the order given.
struct TxtList {
    AvahiStringList* list = nullptr;
    explicit TxtList(const std::vector<std::string>& records) {
        for (auto it = records.rbegin(); it != records.rend(); ++it) {
            list = avahi_string_list_add(list, it->c_str());  // prepends
        }
    }
    ~TxtList() { avahi_string_list_free(list); }
    TxtList(const TxtList&) = delete;
    TxtList& operator=(const TxtList&) = delete;
};

std::string avahiError(int error) {
    return avahi_strerror(error);
}

// Where a service listening on `host` is reachable: a loopback listener is published on the
// loopback interface only (nobody else could connect to it), an IPv4 one over IPv4 only.
struct Scope {
    AvahiIfIndex interface = AVAHI_IF_UNSPEC;
    AvahiProtocol protocol = AVAHI_PROTO_UNSPEC;
};

Scope scopeFor(const std::string& host) {
    Scope s;
    if (host.rfind("127.", 0) == 0 || host == "::1" || host == "localhost") {
        if (const unsigned lo = if_nametoindex("lo"); lo != 0) {
            s.interface = static_cast<AvahiIfIndex>(lo);
        }
    }
    if (host.find(':') == std::string::npos) s.protocol = AVAHI_PROTO_INET;
    return s;
}

}  // namespace

const char* faceboxVersion() {
    return FACEBOX_VERSION;
}

std::string serviceName(const std::string& name) {
    if (name.size() <= 63) return name;
    std::size_t n = 63;
    // Back off continuation bytes (10xxxxxx) so that a character is never cut in two.
    while (n > 0 && (static_cast<unsigned char>(name[n]) & 0xC0) == 0x80) --n;
    return name.substr(0, n);
}

Advertisement advertisementFor(const Config& config, std::uint16_t http_port) {
    Advertisement ad;
    ad.name = config.box.name;
    ad.http_port = http_port;
    std::string error;
    if (auto hp = parseHostPort(config.http.listen, {}, error)) ad.http_host = hp->host;
    if (config.remote.enabled) {
        if (auto hp = parseHostPort(config.remote.listen, {}, error)) {
            ad.remote_port = hp->port;
            ad.remote_host = hp->host;
        }
    }
    ad.version = faceboxVersion();
    for (const OutputConfig& o : config.outputs) {
        const std::string type = outputTypeName(o.type);
        if (std::find(ad.outputs.begin(), ad.outputs.end(), type) == ad.outputs.end()) {
            ad.outputs.push_back(type);
        }
    }
    return ad;
}

std::vector<std::string> txtRecords(const Advertisement& ad) {
    std::string outputs;
    for (const std::string& o : ad.outputs) outputs += (outputs.empty() ? "" : ",") + o;
    std::vector<std::string> txt = {"txtvers=1", "name=" + ad.name, "version=" + ad.version,
                                    "outputs=" + outputs};
    if (ad.remote_port) txt.push_back("remote=" + std::to_string(*ad.remote_port));
    txt.push_back("path=" + ad.http_path);
    return txt;
}

// --- advertising -------------------------------------------------------------------------

struct Advertiser::Impl {
    Advertisement ad;
    // Avahi thread only (or before it starts / after it stops):
    std::string name;  // the service name, renamed on collisions
    AvahiThreadedPoll* poll = nullptr;
    AvahiClient* client = nullptr;
    AvahiEntryGroup* group = nullptr;  // owned by the client
    AvahiTimeout* reconnect_timer = nullptr;
    bool warned = false;  // the no-daemon warning is logged once per absence
    bool named_thread = false;

    mutable std::mutex mutex;
    DiscoveryStatus status;

    [[nodiscard]] const AvahiPoll* api() const { return avahi_threaded_poll_get(poll); }

    void setStatus(const std::string& state, const std::string& warning) {
        std::lock_guard lock(mutex);
        status.state = state;
        status.name = name;
        status.warning = warning;
    }

    void noDaemon(const std::string& detail) {
        setStatus("waiting", kNoDaemon);
        if (!warned) {
            spdlog::warn("discovery: {}{}", kNoDaemon, detail.empty() ? "" : " (" + detail + ")");
        }
        warned = true;
    }

    void fail(const std::string& what) {
        setStatus("failed", "Avahi: " + what);
        spdlog::warn("discovery: not advertised: Avahi: {}", what);
    }

    // A new client after `ms` (0: at once, but outside the callback that asks for it).
    void reconnectIn(unsigned ms) {
        timeval tv{};
        avahi_elapse_time(&tv, ms, 0);
        if (reconnect_timer) {
            api()->timeout_update(reconnect_timer, &tv);
        } else {
            reconnect_timer = api()->timeout_new(api(), &tv, &Impl::onReconnect, this);
        }
    }

    static void onReconnect(AvahiTimeout* t, void* self) {
        auto* s = static_cast<Impl*>(self);
        if (!s->named_thread) {
            pthread_setname_np(pthread_self(), "fb-avahi");
            s->named_thread = true;
        }
        s->api()->timeout_update(t, nullptr);  // disarmed until asked again
        if (s->client) {
            avahi_client_free(s->client);  // frees the group too
            s->client = nullptr;
            s->group = nullptr;
        }
        s->connect();
    }

    void connect() {
        int error = 0;
        // NO_FAIL: with the bus up but no avahi-daemon the client waits (CONNECTING) and
        // publishes when the daemon appears. Without a bus at all it fails: try again later.
        AvahiClient* c =
            avahi_client_new(api(), AVAHI_CLIENT_NO_FAIL, &Impl::onClient, this, &error);
        if (c == nullptr) {
            noDaemon("no D-Bus system bus either: " + avahiError(error));
            reconnectIn(kRetryMs);
            return;
        }
        client = c;
    }

    static void onClient(AvahiClient* c, AvahiClientState state, void* self) {
        auto* s = static_cast<Impl*>(self);
        s->client = c;  // the first calls come from inside avahi_client_new()
        switch (state) {
            case AVAHI_CLIENT_S_RUNNING:
                s->publish();
                break;
            case AVAHI_CLIENT_S_COLLISION:
            case AVAHI_CLIENT_S_REGISTERING:
                // The daemon is (re)registering its host name: withdraw, publish on RUNNING.
                if (s->group) avahi_entry_group_reset(s->group);
                s->setStatus("registering", "");
                break;
            case AVAHI_CLIENT_CONNECTING:
                s->noDaemon("");
                break;
            case AVAHI_CLIENT_FAILURE: {
                const int error = avahi_client_errno(c);
                if (error == AVAHI_ERR_DISCONNECTED) {
                    s->noDaemon("it was running and stopped");
                    s->reconnectIn(0);
                } else {
                    s->fail(avahiError(error) + "; trying again");
                    s->reconnectIn(kRetryMs);
                }
                break;
            }
        }
    }

    static void onGroup(AvahiEntryGroup* g, AvahiEntryGroupState state, void* self) {
        auto* s = static_cast<Impl*>(self);
        s->group = g;
        switch (state) {
            case AVAHI_ENTRY_GROUP_ESTABLISHED:
                s->setStatus("advertised", "");
                s->warned = false;
                spdlog::info("discovery: advertised as \"{}\" ({} port {}{})", s->name,
                             kHttpServiceType, s->ad.http_port,
                             s->ad.remote_port
                                 ? fmt::format(", {} port {}", kOscServiceType, *s->ad.remote_port)
                                 : "");
                break;
            case AVAHI_ENTRY_GROUP_COLLISION:
                s->rename();
                avahi_entry_group_reset(g);
                s->publish();
                break;
            case AVAHI_ENTRY_GROUP_FAILURE:
                s->fail(avahiError(avahi_client_errno(avahi_entry_group_get_client(g))));
                break;
            default:
                break;
        }
    }

    void rename() {
        char* alternative = avahi_alternative_service_name(name.c_str());
        spdlog::warn("discovery: the name \"{}\" is taken on the network; advertising as \"{}\"",
                     name, alternative);
        name = alternative;
        avahi_free(alternative);
    }

    void publish() {
        if (!group) {
            group = avahi_entry_group_new(client, &Impl::onGroup, this);
            if (!group) {
                fail("entry group: " + avahiError(avahi_client_errno(client)));
                return;
            }
        }
        if (!avahi_entry_group_is_empty(group)) return;  // already published
        // A name another service on this very daemon holds is refused at once (a collision
        // on the network comes later, through onGroup): a few alternatives, then give up.
        for (int attempt = 0; attempt < 16; ++attempt) {
            int r = addServices();
            if (r >= 0) r = avahi_entry_group_commit(group);
            if (r >= 0) {
                setStatus("registering", "");
                return;
            }
            if (r != AVAHI_ERR_COLLISION) {
                fail(avahiError(r));
                return;
            }
            rename();
            avahi_entry_group_reset(group);
        }
        fail("no free name after 16 alternatives of \"" + ad.name + "\"");
    }

    int addServices() {
        const TxtList txt(txtRecords(ad));
        const Scope http = scopeFor(ad.http_host);
        int r = avahi_entry_group_add_service_strlst(
            group, http.interface, http.protocol, static_cast<AvahiPublishFlags>(0), name.c_str(),
            kHttpServiceType, nullptr, nullptr, ad.http_port, txt.list);
        if (r < 0) return r;
        r = avahi_entry_group_add_service_subtype(group, http.interface, http.protocol,
                                                  static_cast<AvahiPublishFlags>(0), name.c_str(),
                                                  kHttpServiceType, nullptr, kFaceboxSubtype);
        if (r < 0 || !ad.remote_port) return r;
        const Scope osc = scopeFor(ad.remote_host);
        return avahi_entry_group_add_service_strlst(
            group, osc.interface, osc.protocol, static_cast<AvahiPublishFlags>(0), name.c_str(),
            kOscServiceType, nullptr, nullptr, *ad.remote_port, txt.list);
    }
};

Advertiser::Advertiser(Advertisement ad) : impl_(std::make_unique<Impl>()) {
    Impl& s = *impl_;
    s.ad = std::move(ad);
    s.name = serviceName(s.ad.name);
    s.setStatus("connecting", "");
    s.poll = avahi_threaded_poll_new();
    if (s.poll == nullptr) {
        s.fail("cannot create its event loop");
        return;
    }
    // The first client is made on the Avahi thread too: its D-Bus calls block, and start-up
    // must not wait on them.
    s.reconnectIn(0);
    if (avahi_threaded_poll_start(s.poll) < 0) {
        s.fail("cannot start its thread");
        s.api()->timeout_free(s.reconnect_timer);
        avahi_threaded_poll_free(s.poll);
        s.poll = nullptr;
    }
}

Advertiser::~Advertiser() {
    Impl& s = *impl_;
    if (s.poll == nullptr) return;
    avahi_threaded_poll_stop(s.poll);           // joins the thread: the objects are ours again
    if (s.client) avahi_client_free(s.client);  // withdraws the services
    if (s.reconnect_timer) s.api()->timeout_free(s.reconnect_timer);
    avahi_threaded_poll_free(s.poll);
}

DiscoveryStatus Advertiser::status() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->status;
}

// --- browsing ----------------------------------------------------------------------------

namespace {

struct Browse {
    AvahiSimplePoll* poll = nullptr;
    AvahiClient* client = nullptr;
    std::map<std::string, DiscoveredBox> boxes;  // by service name
    std::string error;
};

std::string addressText(const AvahiAddress* a, AvahiIfIndex interface) {
    char text[AVAHI_ADDRESS_STR_MAX] = {};
    avahi_address_snprint(text, sizeof text, a);
    std::string s = text;
    // A link-local IPv6 address is useless without its interface.
    if (a->proto == AVAHI_PROTO_INET6 && s.rfind("fe80:", 0) == 0) {
        char name[IF_NAMESIZE] = {};
        if (if_indextoname(static_cast<unsigned>(interface), name)) s += std::string("%") + name;
    }
    return s;
}

void onResolved(AvahiServiceResolver* r, AvahiIfIndex interface, AvahiProtocol /*protocol*/,
                AvahiResolverEvent event, const char* name, const char* /*type*/,
                const char* /*domain*/, const char* host, const AvahiAddress* address,
                uint16_t port, AvahiStringList* txt, AvahiLookupResultFlags /*flags*/, void* self) {
    auto* b = static_cast<Browse*>(self);
    if (event == AVAHI_RESOLVER_FOUND && name && address) {
        DiscoveredBox& box = b->boxes[name];
        box.service = name;
        box.host = host ? host : "";
        box.port = port;
        if (box.interface.empty()) {
            char ifname[IF_NAMESIZE] = {};
            if (if_indextoname(static_cast<unsigned>(interface), ifname)) box.interface = ifname;
        }
        const std::string a = addressText(address, interface);
        if (std::find(box.addresses.begin(), box.addresses.end(), a) == box.addresses.end()) {
            box.addresses.push_back(a);
        }
        if (box.address.empty() ||
            (address->proto == AVAHI_PROTO_INET && box.address.find(':') != std::string::npos)) {
            box.address = a;  // IPv4 first: what a stage network and most tools use
        }
        for (AvahiStringList* l = txt; l; l = avahi_string_list_get_next(l)) {
            char* key = nullptr;
            char* value = nullptr;
            if (avahi_string_list_get_pair(l, &key, &value, nullptr) == 0) {
                box.txt[key] = value ? value : "";
                avahi_free(key);
                avahi_free(value);
            }
        }
        const auto it = box.txt.find("name");
        box.name = it != box.txt.end() && !it->second.empty() ? it->second : box.service;
    }
    avahi_service_resolver_free(r);
}

void onBrowsed(AvahiServiceBrowser* /*browser*/, AvahiIfIndex interface, AvahiProtocol protocol,
               AvahiBrowserEvent event, const char* name, const char* /*type*/, const char* domain,
               AvahiLookupResultFlags /*flags*/, void* self) {
    auto* b = static_cast<Browse*>(self);
    switch (event) {
        case AVAHI_BROWSER_NEW:
            // Resolved under the parent type: the subtype only selects facebox boxes.
            if (!avahi_service_resolver_new(b->client, interface, protocol, name, kHttpServiceType,
                                            domain, AVAHI_PROTO_UNSPEC,
                                            static_cast<AvahiLookupFlags>(0), onResolved, b)) {
                spdlog::warn("discover: cannot resolve \"{}\": {}", name,
                             avahiError(avahi_client_errno(b->client)));
            }
            break;
        case AVAHI_BROWSER_FAILURE:
            b->error = avahiError(avahi_client_errno(b->client));
            avahi_simple_poll_quit(b->poll);
            break;
        default:  // REMOVE, CACHE_EXHAUSTED, ALL_FOR_NOW: the listing runs to the timeout
            break;
    }
}

void onBrowseClient(AvahiClient* c, AvahiClientState state, void* self) {
    auto* b = static_cast<Browse*>(self);
    if (state == AVAHI_CLIENT_FAILURE) {
        b->error = "avahi-daemon went away: " + avahiError(avahi_client_errno(c));
        avahi_simple_poll_quit(b->poll);
    }
}

}  // namespace

std::vector<DiscoveredBox> discoverBoxes(std::chrono::milliseconds timeout) {
    Browse b;
    b.poll = avahi_simple_poll_new();
    if (!b.poll) throw Error("discover: cannot create the Avahi event loop");
    int error = 0;
    b.client = avahi_client_new(avahi_simple_poll_get(b.poll), static_cast<AvahiClientFlags>(0),
                                onBrowseClient, &b, &error);
    if (!b.client) {
        avahi_simple_poll_free(b.poll);
        throw Error(
            "avahi-daemon is not running (" + avahiError(error) +
            "), so boxes cannot be browsed for: start it (systemctl start avahi-daemon) and "
            "try again");
    }
    AvahiServiceBrowser* browser =
        avahi_service_browser_new(b.client, AVAHI_IF_UNSPEC, AVAHI_PROTO_UNSPEC, kFaceboxSubtype,
                                  nullptr, static_cast<AvahiLookupFlags>(0), onBrowsed, &b);
    if (!browser) {
        const std::string why = avahiError(avahi_client_errno(b.client));
        avahi_client_free(b.client);
        avahi_simple_poll_free(b.poll);
        throw Error("discover: cannot browse: " + why);
    }
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
            deadline - std::chrono::steady_clock::now());
        if (left.count() <= 0) break;
        if (avahi_simple_poll_iterate(b.poll, static_cast<int>(left.count())) != 0) break;
    }
    avahi_client_free(b.client);  // the browser and the resolvers still running with it
    avahi_simple_poll_free(b.poll);
    if (!b.error.empty()) throw Error("discover: " + b.error);
    std::vector<DiscoveredBox> boxes;
    for (auto& [service, box] : b.boxes) boxes.push_back(std::move(box));
    std::sort(boxes.begin(), boxes.end(), [](const DiscoveredBox& x, const DiscoveredBox& y) {
        return x.name != y.name ? x.name < y.name : x.service < y.service;
    });
    return boxes;
}

}  // namespace facebox::net
