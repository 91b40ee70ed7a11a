// The vmc, osc and livelink encoders behind makeFrameEncoder() (see udp_encoders.hpp).
// OSC goes through liblo so the bytes are those of the library the receivers' tools are
// tested against; Live Link is hand-written, because no library speaks the Live Link Face
// packet (it is Epic's app's own format, protocols.md section 1).
#include "firmware-app/net/udp_encoders.hpp"
#include "firmware-app/storage/livelink_values.hpp"

#include <lo/lo.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <optional>
#include <utility>

namespace facebox::net {
namespace {


// NaN fails the comparison and becomes 0.
float clampWeight(float w) {
    return w >= 0.F ? std::min(w, 1.F) : 0.F;
}

// Channel i: a blendshape's weight, or past them an eye channel (outputChannelNames()).
float weightAt(const FrameResult& frame, std::size_t i) {
    return clampWeight(channelValue(frame, i));
}

bool endsWith(std::string_view s, std::string_view suffix) {
    return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

// ---------------------------------------------------------------------------------------------
// OSC (vmc and osc): a fixed list of messages per frame, packed into bundles of at most
// kMaxOscDatagram bytes. Message sizes depend only on addresses, names and type tags, never on
// values, so the split is planned once. Plain OSC tools (TouchDesigner, Max, Pure Data,
// oscdump) all unpack bundles; a bundle keeps one frame's values together and the datagram
// count low (some receivers drop more than ~30 packets per rendered frame).

struct OscItem {
    enum class Kind {
        Value,       // f weight                  (osc: <prefix>/<name>)
        NamedValue,  // s name f weight           (vmc: /VMC/Ext/Blend/Val)
        Ok,          // i 1: avatar loaded         (vmc: /VMC/Ext/OK)
        Time,        // f seconds                  (vmc: /VMC/Ext/T)
        Apply,       // no arguments               (vmc: /VMC/Ext/Blend/Apply)
        Frame,       // i frame number, f seconds  (osc: <prefix>/frame)
    };
    Kind kind;
    std::string path;
    std::string name;       // NamedValue
    std::size_t index = 0;  // Value, NamedValue: channel index (outputChannelNames() order)
};

struct BundleDeleter {
    void operator()(void* b) const { lo_bundle_free_recursive(b); }
};
using BundlePtr = std::unique_ptr<void, BundleDeleter>;

class OscEncoder final : public FrameEncoder {
  public:
    explicit OscEncoder(std::vector<OscItem> items) : items_(std::move(items)) { planBundles(); }

    void encode(const FrameResult& frame, double /*fps*/,
                std::vector<std::vector<std::uint8_t>>& out) override {
        // Sender time: seconds since the first frame this encoder saw, so a float keeps
        // millisecond resolution for hours (CLOCK_MONOTONIC since boot would not).
        if (!t0_ns_ || frame.timestamp_ns < *t0_ns_) t0_ns_ = frame.timestamp_ns;
        const auto seconds =
            static_cast<float>(static_cast<double>(frame.timestamp_ns - *t0_ns_) * 1e-9);

        out.resize(bundle_ends_.size());
        std::size_t begin = 0;
        for (std::size_t k = 0; k < bundle_ends_.size(); ++k) {
            const lo_timetag immediate{0U, 1U};
            BundlePtr bundle(lo_bundle_new(immediate));
            for (std::size_t i = begin; i < bundle_ends_[k]; ++i) {
                // The bundle takes the message: lo_bundle_free_recursive frees it.
                lo_message m = build(items_[i], frame, seconds);
                if (lo_bundle_add_message(bundle.get(), items_[i].path.c_str(), m) != 0) {
                    lo_message_free(m);
                }
            }
            std::size_t size = lo_bundle_length(bundle.get());
            out[k].resize(size);
            lo_bundle_serialise(bundle.get(), out[k].data(), &size);
            out[k].resize(size);
            begin = bundle_ends_[k];
        }
    }

  private:
    static lo_message build(const OscItem& item, const FrameResult& frame, float seconds) {
        lo_message m = lo_message_new();
        switch (item.kind) {
            case OscItem::Kind::Value:
                lo_message_add_float(m, weightAt(frame, item.index));
                break;
            case OscItem::Kind::NamedValue:
                lo_message_add_string(m, item.name.c_str());
                lo_message_add_float(m, weightAt(frame, item.index));
                break;
            case OscItem::Kind::Ok:
                lo_message_add_int32(m, 1);
                break;
            case OscItem::Kind::Time:
                lo_message_add_float(m, seconds);
                break;
            case OscItem::Kind::Apply:
                break;
            case OscItem::Kind::Frame:
                // int32 on the wire; wraps after 2^31 frames (a year at 60 fps).
                lo_message_add_int32(m, static_cast<std::int32_t>(frame.frame & 0x7fffffffU));
                lo_message_add_float(m, seconds);
                break;
        }
        return m;
    }

    void planBundles() {
        constexpr std::size_t kBundleHeader = 16;  // "#bundle\0" + timetag
        const FrameResult zero;
        std::size_t used = kBundleHeader;
        for (std::size_t i = 0; i < items_.size(); ++i) {
            lo_message m = build(items_[i], zero, 0.F);
            const std::size_t cost = 4 + lo_message_length(m, items_[i].path.c_str());
            lo_message_free(m);
            if (used + cost > kMaxOscDatagram && used > kBundleHeader) {
                bundle_ends_.push_back(i);
                used = kBundleHeader;
            }
            used += cost;
        }
        if (!items_.empty()) bundle_ends_.push_back(items_.size());
    }

    std::vector<OscItem> items_;
    std::vector<std::size_t> bundle_ends_;  // bundle k holds items_[ends[k-1], ends[k])
    std::optional<std::int64_t> t0_ns_;
};

std::unique_ptr<FrameEncoder> makeVmc(const OutputConfig& output, const Layout& layout) {
    // OK and T first, the values, Apply last: a receiver applies only once all values of the
    // frame arrived, also when they span two bundles.
    std::vector<OscItem> items;
    items.push_back({OscItem::Kind::Ok, "/VMC/Ext/OK", {}, 0});
    items.push_back({OscItem::Kind::Time, "/VMC/Ext/T", {}, 0});
    const std::vector<std::string> names = outputChannelNames(layout);
    for (std::size_t i = 0; i < names.size(); ++i) {
        items.push_back({OscItem::Kind::NamedValue, "/VMC/Ext/Blend/Val",
                         styledName(names[i], output.names), i});
    }
    items.push_back({OscItem::Kind::Apply, "/VMC/Ext/Blend/Apply", {}, 0});
    return std::make_unique<OscEncoder>(std::move(items));
}

std::unique_ptr<FrameEncoder> makeOsc(const OutputConfig& output, const Layout& layout) {
    std::string prefix = output.prefix;
    while (!prefix.empty() && prefix.back() == '/') prefix.pop_back();
    std::vector<OscItem> items;
    const std::vector<std::string> names = outputChannelNames(layout);
    for (std::size_t i = 0; i < names.size(); ++i) {
        items.push_back({OscItem::Kind::Value, prefix + "/" + styledName(names[i], output.names),
                         {}, i});
    }
    // Last, like VMC's Apply: when it arrives, the frame's values have.
    items.push_back({OscItem::Kind::Frame, prefix + "/frame", {}, 0});
    return std::make_unique<OscEncoder>(std::move(items));
}

// ---------------------------------------------------------------------------------------------
// Live Link Face: [version 6][D][device id][S][subject][frame][subframe][rate num][rate den]
// [61][61 float32], all big-endian (protocols.md section 1). The header up to the frame
// number never changes and is built once.
//
// Left/Right: facebox's names are ARKit's, where "Left" is the actor's own left. mirror = false
// sends them under those names unchanged; mirror = true swaps every Left/Right pair.
// Unreal's Live Link Face source in its default, non-mirrored mode swaps Left and Right
// (protocols.md), so with mirror = false the character moves as the actor's mirror image.

void putU32(std::uint8_t* p, std::uint32_t v) {
    p[0] = static_cast<std::uint8_t>(v >> 24);
    p[1] = static_cast<std::uint8_t>(v >> 16);
    p[2] = static_cast<std::uint8_t>(v >> 8);
    p[3] = static_cast<std::uint8_t>(v);
}

void appendString(std::vector<std::uint8_t>& out, std::string_view s) {
    const std::size_t at = out.size();
    out.resize(at + 4 + s.size());
    putU32(out.data() + at, static_cast<std::uint32_t>(s.size()));
    std::memcpy(out.data() + at + 4, s.data(), s.size());
}

// "facebox-<hostname>", short: Unreal keeps about 500 bytes for both strings.
std::string deviceId() {
    std::array<char, 256> host{};
    if (gethostname(host.data(), host.size() - 1) != 0 || host[0] == '\0') return "facebox";
    return "facebox-" + std::string(host.data()).substr(0, 32);
}

class LiveLinkEncoder final : public FrameEncoder {
  public:
    LiveLinkEncoder(const OutputConfig& output, const Layout& layout)
        : values_(layout, output.mirror) {
        header_.push_back(6);  // packet version
        appendString(header_, deviceId());
        appendString(header_, output.subject);
    }

    void encode(const FrameResult& frame, double /*fps*/,
                std::vector<std::vector<std::uint8_t>>& out) override {
        std::array<float, kLiveLinkValueCount> values{};
        values_.fill(frame, values);
        // The frame time as the app sends it: the timecode's frame of day, its sub-frame and
        // rate (Unreal's qualified frame time), so boxes and the app line up by timecode.
        const Timecode& tc = frame.timecode;
        const std::int32_t num = isTimecodeRate(tc.rate) ? tc.rate : 30;
        const std::int32_t den = 1;
        float subframe = tc.subframe;
        if (!(subframe >= 0.F && subframe < 1.F)) subframe = 0.F;

        out.resize(1);
        std::vector<std::uint8_t>& d = out[0];
        d.resize(header_.size() + 17 + 4 * values.size());
        std::copy(header_.begin(), header_.end(), d.begin());
        std::uint8_t* p = d.data() + header_.size();
        putU32(p, static_cast<std::uint32_t>(tc.frameOfDay()));  // int32 frame number (< 5.2M)
        putU32(p + 4, std::bit_cast<std::uint32_t>(subframe));
        putU32(p + 8, static_cast<std::uint32_t>(num));
        putU32(p + 12, static_cast<std::uint32_t>(den));
        p[16] = static_cast<std::uint8_t>(values.size());
        p += 17;
        for (const float v : values) {
            putU32(p, std::bit_cast<std::uint32_t>(v));
            p += 4;
        }
    }

  private:
    std::vector<std::uint8_t> header_;  // version, device id, subject
    LiveLinkValues values_;
};

}  // namespace

std::unique_ptr<FrameEncoder> makeFrameEncoder(const OutputConfig& output, const Layout& layout) {
    switch (output.type) {
        case OutputType::Vmc:
            return makeVmc(output, layout);
        case OutputType::Osc:
            return makeOsc(output, layout);
        case OutputType::LiveLink:
            return std::make_unique<LiveLinkEncoder>(output, layout);
    }
    return nullptr;
}

std::string styledName(const std::string& arkit_name, NameStyle style) {
    std::string name = arkit_name;
    switch (style) {
        case NameStyle::Camel:
            break;
        case NameStyle::Pascal:
            if (!name.empty() && name[0] >= 'a' && name[0] <= 'z')
                name[0] = static_cast<char>(name[0] - 32);
            break;
        case NameStyle::Underscore:
            if (name.size() > 4 && endsWith(name, "Left")) {
                name.replace(name.size() - 4, 4, "_L");
            } else if (name.size() > 5 && endsWith(name, "Right")) {
                name.replace(name.size() - 5, 5, "_R");
            }
            break;
    }
    return name;
}

int defaultPort(OutputType type) {
    switch (type) {
        case OutputType::Vmc:
            return 39539;
        case OutputType::Osc:
            return 9000;
        case OutputType::LiveLink:
            return 11111;
    }
    return 0;
}

const std::array<std::string_view, 61>& liveLinkNames() {
    return liveLinkValueNames();
}

}  // namespace facebox::net
