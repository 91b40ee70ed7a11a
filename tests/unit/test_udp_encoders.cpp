// The UDP output encoders, checked against parsers that are not ours: VMC and OSC bundles read
// back with liblo's deserialiser and dispatched through a liblo server; Live Link read by a
// decoder written here from the table in protocols.md section 1.
#include <gtest/gtest.h>
#include <lo/lo.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "firmware-app/config/default_config.hpp"
#include "firmware-app/net/udp_encoders.hpp"

namespace facebox::net {
namespace {

using Datagrams = std::vector<std::vector<std::uint8_t>>;

struct Names {
    const char* camel;
    const char* pascal;
    const char* underscore;
};

// Apple's 52 names in Unreal's Live Link order (protocols.md sections 1 and 4).
constexpr std::array<Names, 52> kArkit = {{
    {"eyeBlinkLeft", "EyeBlinkLeft", "eyeBlink_L"},
    {"eyeLookDownLeft", "EyeLookDownLeft", "eyeLookDown_L"},
    {"eyeLookInLeft", "EyeLookInLeft", "eyeLookIn_L"},
    {"eyeLookOutLeft", "EyeLookOutLeft", "eyeLookOut_L"},
    {"eyeLookUpLeft", "EyeLookUpLeft", "eyeLookUp_L"},
    {"eyeSquintLeft", "EyeSquintLeft", "eyeSquint_L"},
    {"eyeWideLeft", "EyeWideLeft", "eyeWide_L"},
    {"eyeBlinkRight", "EyeBlinkRight", "eyeBlink_R"},
    {"eyeLookDownRight", "EyeLookDownRight", "eyeLookDown_R"},
    {"eyeLookInRight", "EyeLookInRight", "eyeLookIn_R"},
    {"eyeLookOutRight", "EyeLookOutRight", "eyeLookOut_R"},
    {"eyeLookUpRight", "EyeLookUpRight", "eyeLookUp_R"},
    {"eyeSquintRight", "EyeSquintRight", "eyeSquint_R"},
    {"eyeWideRight", "EyeWideRight", "eyeWide_R"},
    {"jawForward", "JawForward", "jawForward"},
    {"jawLeft", "JawLeft", "jaw_L"},
    {"jawRight", "JawRight", "jaw_R"},
    {"jawOpen", "JawOpen", "jawOpen"},
    {"mouthClose", "MouthClose", "mouthClose"},
    {"mouthFunnel", "MouthFunnel", "mouthFunnel"},
    {"mouthPucker", "MouthPucker", "mouthPucker"},
    {"mouthLeft", "MouthLeft", "mouth_L"},
    {"mouthRight", "MouthRight", "mouth_R"},
    {"mouthSmileLeft", "MouthSmileLeft", "mouthSmile_L"},
    {"mouthSmileRight", "MouthSmileRight", "mouthSmile_R"},
    {"mouthFrownLeft", "MouthFrownLeft", "mouthFrown_L"},
    {"mouthFrownRight", "MouthFrownRight", "mouthFrown_R"},
    {"mouthDimpleLeft", "MouthDimpleLeft", "mouthDimple_L"},
    {"mouthDimpleRight", "MouthDimpleRight", "mouthDimple_R"},
    {"mouthStretchLeft", "MouthStretchLeft", "mouthStretch_L"},
    {"mouthStretchRight", "MouthStretchRight", "mouthStretch_R"},
    {"mouthRollLower", "MouthRollLower", "mouthRollLower"},
    {"mouthRollUpper", "MouthRollUpper", "mouthRollUpper"},
    {"mouthShrugLower", "MouthShrugLower", "mouthShrugLower"},
    {"mouthShrugUpper", "MouthShrugUpper", "mouthShrugUpper"},
    {"mouthPressLeft", "MouthPressLeft", "mouthPress_L"},
    {"mouthPressRight", "MouthPressRight", "mouthPress_R"},
    {"mouthLowerDownLeft", "MouthLowerDownLeft", "mouthLowerDown_L"},
    {"mouthLowerDownRight", "MouthLowerDownRight", "mouthLowerDown_R"},
    {"mouthUpperUpLeft", "MouthUpperUpLeft", "mouthUpperUp_L"},
    {"mouthUpperUpRight", "MouthUpperUpRight", "mouthUpperUp_R"},
    {"browDownLeft", "BrowDownLeft", "browDown_L"},
    {"browDownRight", "BrowDownRight", "browDown_R"},
    {"browInnerUp", "BrowInnerUp", "browInnerUp"},
    {"browOuterUpLeft", "BrowOuterUpLeft", "browOuterUp_L"},
    {"browOuterUpRight", "BrowOuterUpRight", "browOuterUp_R"},
    {"cheekPuff", "CheekPuff", "cheekPuff"},
    {"cheekSquintLeft", "CheekSquintLeft", "cheekSquint_L"},
    {"cheekSquintRight", "CheekSquintRight", "cheekSquint_R"},
    {"noseSneerLeft", "NoseSneerLeft", "noseSneer_L"},
    {"noseSneerRight", "NoseSneerRight", "noseSneer_R"},
    {"tongueOut", "TongueOut", "tongueOut"},
}};

Layout layoutOf(const std::vector<std::string>& names) {
    Layout l;
    for (const std::string& n : names) l.blendshapes.push_back({n, 0, {}});
    return l;
}

Layout allArkit() {
    std::vector<std::string> names;
    names.reserve(kArkit.size());
    for (const Names& n : kArkit) names.emplace_back(n.camel);
    return layoutOf(names);
}

// Weights 0.01 * (i + 1), except a few out of range to check the clamping.
FrameResult frameFor(const Layout& layout, std::uint64_t number = 42) {
    FrameResult f;
    f.frame = number;
    f.timestamp_ns = 7'000'000'000LL;
    f.solved = true;
    for (std::size_t i = 0; i < layout.blendshapes.size(); ++i) {
        f.weights.push_back(0.01F * static_cast<float>(i + 1));
    }
    return f;
}

float clamped(float w) {
    return std::isnan(w) ? 0.F : std::clamp(w, 0.F, 1.F);
}

// ---------------------------------------------------------------------------------------------
// OSC, read back with liblo.

struct OscMsg {
    std::string path;
    std::string types;
    std::vector<std::string> s;
    std::vector<float> f;
    std::vector<std::int32_t> i;
};

std::uint32_t be32(const std::uint8_t* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
           std::uint32_t{p[3]};
}

void collectArgs(lo_message m, OscMsg& out) {
    out.types = lo_message_get_types(m);
    lo_arg** argv = lo_message_get_argv(m);
    for (std::size_t k = 0; k < out.types.size(); ++k) {
        // liblo points into the packed message: an lo_arg* there is only 4-byte aligned, less
        // than the union's own alignment, so reading a member through it is undefined behaviour
        // (UBSan says so). The bytes are copied out instead.
        const auto* raw = reinterpret_cast<const char*>(argv[k]);
        switch (out.types[k]) {
            case LO_STRING:
                out.s.emplace_back(raw);
                break;
            case LO_FLOAT: {
                float f = 0;
                std::memcpy(&f, raw, sizeof f);
                out.f.push_back(f);
                break;
            }
            case LO_INT32: {
                std::int32_t i = 0;
                std::memcpy(&i, raw, sizeof i);
                out.i.push_back(i);
                break;
            }
            default:
                ADD_FAILURE() << "unexpected OSC type " << out.types[k] << " at " << out.path;
        }
    }
}

// One datagram: an OSC 1.0 bundle (timetag "immediately") whose elements are messages, each
// deserialised by liblo.
std::vector<OscMsg> parseBundle(std::vector<std::uint8_t> d) {
    std::vector<OscMsg> msgs;
    EXPECT_GE(d.size(), 16U);
    if (d.size() < 16) return msgs;
    EXPECT_EQ(std::memcmp(d.data(), "#bundle\0", 8), 0);
    EXPECT_EQ(be32(d.data() + 8), 0U);
    EXPECT_EQ(be32(d.data() + 12), 1U);  // immediately
    std::size_t off = 16;
    while (off < d.size()) {
        EXPECT_LE(off + 4, d.size());
        if (off + 4 > d.size()) break;
        const std::size_t n = be32(d.data() + off);
        EXPECT_EQ(n % 4, 0U);
        EXPECT_LE(off + 4 + n, d.size());
        if (off + 4 + n > d.size()) break;
        void* elem = d.data() + off + 4;
        int result = -1;
        lo_message m = lo_message_deserialise(elem, n, &result);
        EXPECT_EQ(result, 0);
        EXPECT_NE(m, nullptr);
        if (m == nullptr) break;
        OscMsg msg;
        msg.path = lo_get_path(elem, static_cast<ssize_t>(n));
        collectArgs(m, msg);
        lo_message_free(m);
        msgs.push_back(std::move(msg));
        off += 4 + n;
    }
    return msgs;
}

// What a liblo server receiving the datagrams dispatches (bundles unpacked by liblo).
struct Dispatched {
    std::vector<OscMsg> msgs;
    int bundles = 0;
};

Dispatched dispatchThroughLiblo(const Datagrams& datagrams) {
    Dispatched out;
    lo_server server = lo_server_new_with_proto(nullptr, LO_UDP, nullptr);
    EXPECT_NE(server, nullptr);
    if (server == nullptr) return out;
    lo_server_add_method(
        server, nullptr, nullptr,
        [](const char* path, const char*, lo_arg**, int, lo_message m, void* user) {
            OscMsg msg;
            msg.path = path;
            collectArgs(m, msg);
            static_cast<Dispatched*>(user)->msgs.push_back(std::move(msg));
            return 0;
        },
        &out);
    lo_server_add_bundle_handlers(
        server,
        [](lo_timetag, void* user) {
            ++static_cast<Dispatched*>(user)->bundles;
            return 0;
        },
        [](void*) { return 0; }, &out);
    for (const auto& d : datagrams) {
        std::vector<std::uint8_t> copy = d;
        EXPECT_EQ(lo_server_dispatch_data(server, copy.data(), copy.size()),
                  static_cast<int>(copy.size()));
    }
    lo_server_free(server);
    return out;
}

std::vector<OscMsg> parseAll(const Datagrams& datagrams) {
    std::vector<OscMsg> all;
    for (const auto& d : datagrams) {
        EXPECT_LE(d.size(), kMaxOscDatagram);
        for (OscMsg& m : parseBundle(d)) all.push_back(std::move(m));
    }
    return all;
}

OutputConfig outputOf(OutputType type, NameStyle names = NameStyle::Camel) {
    OutputConfig o;
    o.type = type;
    o.target = "127.0.0.1:1";
    o.names = names;
    return o;
}

// Checks one VMC frame: OK and T, one Val per channel (the blendshapes in layout order, then
// the eyes' channels) with the styled name and the clamped value, and exactly one Apply, the
// last message of the last datagram.
void expectVmcFrame(const Datagrams& datagrams, const Layout& layout, const FrameResult& frame,
                    NameStyle style) {
    ASSERT_FALSE(datagrams.empty());
    const std::vector<OscMsg> msgs = parseAll(datagrams);
    ASSERT_FALSE(msgs.empty());
    EXPECT_EQ(msgs.back().path, "/VMC/Ext/Blend/Apply");
    EXPECT_EQ(msgs.back().types, "");
    int applies = 0, oks = 0, times = 0;
    std::vector<const OscMsg*> vals;
    for (const OscMsg& m : msgs) {
        if (m.path == "/VMC/Ext/Blend/Apply") {
            ++applies;
        } else if (m.path == "/VMC/Ext/OK") {
            ++oks;
            EXPECT_EQ(m.types, "i");
            EXPECT_EQ(m.i, std::vector<std::int32_t>{1});
        } else if (m.path == "/VMC/Ext/T") {
            ++times;
            EXPECT_EQ(m.types, "f");
        } else if (m.path == "/VMC/Ext/Blend/Val") {
            EXPECT_EQ(m.types, "sf");
            vals.push_back(&m);
        } else {
            ADD_FAILURE() << "unexpected address " << m.path;
        }
    }
    EXPECT_EQ(applies, 1);
    EXPECT_EQ(oks, 1);
    EXPECT_EQ(times, 1);
    const std::vector<std::string> names = outputChannelNames(layout);
    ASSERT_EQ(vals.size(), names.size());
    ASSERT_EQ(names.size(), layout.blendshapes.size() + 7 * layout.eyes.size());
    for (std::size_t i = 0; i < vals.size(); ++i) {
        ASSERT_EQ(vals[i]->s.size(), 1U);
        ASSERT_EQ(vals[i]->f.size(), 1U);
        EXPECT_EQ(vals[i]->s[0], styledName(names[i], style));
        EXPECT_EQ(vals[i]->f[0], clamped(channelValue(frame, i))) << names[i];
    }
    // Apply only in the last datagram.
    for (std::size_t k = 0; k + 1 < datagrams.size(); ++k) {
        for (const OscMsg& m : parseBundle(datagrams[k])) EXPECT_NE(m.path, "/VMC/Ext/Blend/Apply");
    }
}

// ---------------------------------------------------------------------------------------------

TEST(StyledName, AllArkitNames) {
    for (const Names& n : kArkit) {
        EXPECT_EQ(styledName(n.camel, NameStyle::Camel), n.camel);
        EXPECT_EQ(styledName(n.camel, NameStyle::Pascal), n.pascal);
        EXPECT_EQ(styledName(n.camel, NameStyle::Underscore), n.underscore);
    }
}

TEST(StyledName, EdgeCases) {
    EXPECT_EQ(styledName("", NameStyle::Camel), "");
    EXPECT_EQ(styledName("", NameStyle::Pascal), "");
    EXPECT_EQ(styledName("", NameStyle::Underscore), "");
    // A bare side has no stem to attach "_L" to.
    EXPECT_EQ(styledName("Left", NameStyle::Underscore), "Left");
    EXPECT_EQ(styledName("Right", NameStyle::Underscore), "Right");
    EXPECT_EQ(styledName("xLeft", NameStyle::Underscore), "x_L");
    // Only a trailing, capitalised side is rewritten.
    EXPECT_EQ(styledName("browLeftUp", NameStyle::Underscore), "browLeftUp");
    EXPECT_EQ(styledName("eyeBlinkleft", NameStyle::Underscore), "eyeBlinkleft");
    EXPECT_EQ(styledName("eyeBlink_L", NameStyle::Underscore), "eyeBlink_L");
    // Camel keeps the config's spelling; Pascal touches only a leading lower-case letter.
    EXPECT_EQ(styledName("JawOpen", NameStyle::Camel), "JawOpen");
    EXPECT_EQ(styledName("JawOpen", NameStyle::Pascal), "JawOpen");
    EXPECT_EQ(styledName("brow_up.2", NameStyle::Pascal), "Brow_up.2");
    EXPECT_EQ(styledName("9lives", NameStyle::Pascal), "9lives");
    EXPECT_EQ(styledName("eyeBlink_L", NameStyle::Pascal), "EyeBlink_L");
    EXPECT_EQ(styledName("a", NameStyle::Pascal), "A");
}

TEST(LiveLinkNames, ProtocolsOrder) {
    const auto& names = liveLinkNames();
    for (std::size_t i = 0; i < kArkit.size(); ++i) EXPECT_EQ(names[i], kArkit[i].pascal) << i;
    EXPECT_EQ(names[17], "JawOpen");
    const std::array<const char*, 9> rotations = {"HeadYaw",     "HeadPitch",     "HeadRoll",
                                                  "LeftEyeYaw",  "LeftEyePitch",  "LeftEyeRoll",
                                                  "RightEyeYaw", "RightEyePitch", "RightEyeRoll"};
    for (std::size_t i = 0; i < rotations.size(); ++i) EXPECT_EQ(names[52 + i], rotations[i]);
}

TEST(DefaultPort, PerType) {
    EXPECT_EQ(defaultPort(OutputType::Vmc), 39539);
    EXPECT_EQ(defaultPort(OutputType::Osc), 9000);
    EXPECT_EQ(defaultPort(OutputType::LiveLink), 11111);
}

TEST(VmcEncoder, AllArkitShapesSplitIntoBundlesUnder1400Bytes) {
    const Layout layout = allArkit();
    FrameResult frame = frameFor(layout);
    frame.weights[3] = -0.5F;
    frame.weights[4] = 1.5F;
    frame.weights[5] = std::numeric_limits<float>::quiet_NaN();
    auto enc = makeFrameEncoder(outputOf(OutputType::Vmc), layout);
    Datagrams out;
    enc->encode(frame, 60.0, out);
    EXPECT_GE(out.size(), 2U);  // 52 values are ~2.5 KB
    expectVmcFrame(out, layout, frame, NameStyle::Camel);
    const std::vector<OscMsg> msgs = parseAll(out);
    EXPECT_EQ(msgs[0].path, "/VMC/Ext/OK");  // OK and T lead the frame
    EXPECT_EQ(msgs[1].path, "/VMC/Ext/T");
}

TEST(VmcEncoder, NameStylesAndTime) {
    const Layout layout = allArkit();
    for (const NameStyle style : {NameStyle::Pascal, NameStyle::Underscore}) {
        auto enc = makeFrameEncoder(outputOf(OutputType::Vmc, style), layout);
        Datagrams out;
        FrameResult frame = frameFor(layout);
        enc->encode(frame, 30.0, out);
        expectVmcFrame(out, layout, frame, style);
        // T: seconds since the first frame the encoder saw.
        frame.timestamp_ns += 250'000'000;
        enc->encode(frame, 30.0, out);
        expectVmcFrame(out, layout, frame, style);
        for (const OscMsg& m : parseAll(out)) {
            if (m.path == "/VMC/Ext/T") {
                EXPECT_FLOAT_EQ(m.f.at(0), 0.25F);
            }
        }
    }
}

TEST(VmcEncoder, LibloServerDispatchesEveryMessage) {
    const Layout layout = allArkit();
    const FrameResult frame = frameFor(layout);
    auto enc = makeFrameEncoder(outputOf(OutputType::Vmc, NameStyle::Pascal), layout);
    Datagrams out;
    enc->encode(frame, 60.0, out);
    const Dispatched got = dispatchThroughLiblo(out);
    EXPECT_EQ(got.bundles, static_cast<int>(out.size()));
    ASSERT_EQ(got.msgs.size(), layout.blendshapes.size() + 3);
    EXPECT_EQ(got.msgs.back().path, "/VMC/Ext/Blend/Apply");
    std::map<std::string, float> values;
    for (const OscMsg& m : got.msgs) {
        if (m.path == "/VMC/Ext/Blend/Val") values[m.s.at(0)] = m.f.at(0);
    }
    ASSERT_EQ(values.size(), 52U);
    EXPECT_EQ(values["JawOpen"], frame.weights[17]);
    EXPECT_EQ(values["EyeBlinkLeft"], frame.weights[0]);
}

TEST(VmcEncoder, DefaultConfigLayout) {
    const Layout layout = defaultConfig().layout;
    ASSERT_FALSE(layout.blendshapes.empty());
    auto enc = makeFrameEncoder(outputOf(OutputType::Vmc), layout);
    Datagrams out;
    const FrameResult frame = frameFor(layout);
    enc->encode(frame, 30.0, out);
    expectVmcFrame(out, layout, frame, NameStyle::Camel);
}

TEST(VmcEncoder, UnsolvedFramesAreEncodedAndBuffersReused) {
    const Layout layout = allArkit();
    FrameResult frame = frameFor(layout);
    frame.solved = false;  // calibrating: the animated pose to make
    auto enc = makeFrameEncoder(outputOf(OutputType::Vmc), layout);
    Datagrams out;
    enc->encode(frame, 30.0, out);
    expectVmcFrame(out, layout, frame, NameStyle::Camel);
    const std::size_t count = out.size();
    const std::uint8_t* first = out[0].data();
    frame.weights.assign(frame.weights.size(), 0.5F);
    enc->encode(frame, 30.0, out);
    EXPECT_EQ(out.size(), count);
    EXPECT_EQ(out[0].data(), first);  // same storage: sizes do not change between frames
    expectVmcFrame(out, layout, frame, NameStyle::Camel);
}

TEST(OscEncoder, OneMessagePerShapeUnderPrefixThenFrame) {
    const Layout layout = allArkit();
    FrameResult frame = frameFor(layout, 1234);
    frame.weights[0] = 2.0F;
    OutputConfig o = outputOf(OutputType::Osc);
    auto enc = makeFrameEncoder(o, layout);
    Datagrams out;
    enc->encode(frame, 60.0, out);
    EXPECT_GE(out.size(), 2U);
    const std::vector<OscMsg> msgs = parseAll(out);
    ASSERT_EQ(msgs.size(), layout.blendshapes.size() + 1);
    for (std::size_t i = 0; i < layout.blendshapes.size(); ++i) {
        EXPECT_EQ(msgs[i].path, "/facebox/" + layout.blendshapes[i].name);
        EXPECT_EQ(msgs[i].types, "f");
        EXPECT_EQ(msgs[i].f.at(0), clamped(frame.weights[i]));
    }
    EXPECT_EQ(msgs.back().path, "/facebox/frame");
    EXPECT_EQ(msgs.back().types, "if");
    EXPECT_EQ(msgs.back().i.at(0), 1234);
    EXPECT_EQ(msgs.back().f.at(0), 0.F);
    const Dispatched got = dispatchThroughLiblo(out);
    EXPECT_EQ(got.msgs.size(), msgs.size());
}

TEST(OscEncoder, PrefixAndStyle) {
    const Layout layout = layoutOf({"jawOpen", "eyeBlinkLeft"});
    OutputConfig o = outputOf(OutputType::Osc, NameStyle::Underscore);
    o.prefix = "/fb/face/";
    auto enc = makeFrameEncoder(o, layout);
    Datagrams out;
    enc->encode(frameFor(layout), 60.0, out);
    ASSERT_EQ(out.size(), 1U);
    const std::vector<OscMsg> msgs = parseAll(out);
    ASSERT_EQ(msgs.size(), 3U);
    EXPECT_EQ(msgs[0].path, "/fb/face/jawOpen");
    EXPECT_EQ(msgs[1].path, "/fb/face/eyeBlink_L");
    EXPECT_EQ(msgs[2].path, "/fb/face/frame");
}

// ---------------------------------------------------------------------------------------------
// Live Link, read by a decoder written from protocols.md section 1 (not from the encoder).

struct LiveLinkPacket {
    int version = -1;
    std::string device;
    std::string subject;
    std::int32_t frame = 0;
    float subframe = -1.F;
    std::int32_t rate_num = 0;
    std::int32_t rate_den = 0;
    int count = 0;
    std::vector<float> values;
};

LiveLinkPacket decodeLiveLink(const std::vector<std::uint8_t>& d) {
    LiveLinkPacket p;
    std::size_t at = 0;
    bool ok = true;
    auto need = [&](std::size_t n) {
        if (at + n > d.size()) ok = false;
        return ok;
    };
    auto i32 = [&]() {
        if (!need(4)) return std::int32_t{0};
        const auto v = static_cast<std::int32_t>(be32(d.data() + at));
        at += 4;
        return v;
    };
    auto f32 = [&]() { return std::bit_cast<float>(i32()); };
    auto str = [&]() {
        const std::int32_t n = i32();
        if (n < 0 || !need(static_cast<std::size_t>(n))) return std::string();
        std::string s(reinterpret_cast<const char*>(d.data() + at), static_cast<std::size_t>(n));
        at += static_cast<std::size_t>(n);
        return s;
    };
    if (!need(1)) return p;
    p.version = d[at++];
    p.device = str();
    p.subject = str();
    p.frame = i32();
    p.subframe = f32();
    p.rate_num = i32();
    p.rate_den = i32();
    if (!need(1)) return p;
    p.count = d[at++];
    for (int k = 0; k < p.count && ok; ++k) p.values.push_back(f32());
    EXPECT_TRUE(ok) << "packet truncated";
    EXPECT_EQ(at, d.size()) << "trailing bytes";
    return p;
}

LiveLinkPacket encodeLiveLink(const Layout& layout, const FrameResult& frame, double fps,
                              bool mirror = false, const std::string& subject = "iPhoneXFaceAR") {
    OutputConfig o = outputOf(OutputType::LiveLink);
    o.mirror = mirror;
    o.subject = subject;
    auto enc = makeFrameEncoder(o, layout);
    Datagrams out;
    enc->encode(frame, fps, out);
    EXPECT_EQ(out.size(), 1U);
    if (out.empty()) return {};
    LiveLinkPacket p = decodeLiveLink(out[0]);
    EXPECT_EQ(out[0].size(), 270 + p.device.size() + p.subject.size());
    return p;
}

TEST(LiveLinkEncoder, PacketLayout) {
    const Layout layout = allArkit();
    FrameResult frame = frameFor(layout, 123456);
    frame.weights[17] = 0.75F;  // jawOpen
    frame.weights[2] = 3.0F;
    // 10:20:30:15 and a quarter at 60: frame of day ((10*60+20)*60+30)*60+15.
    frame.timecode = timecodeOfDay(nsOfDay(Timecode{10, 20, 30, 15, 0.25F, 60}), 60);
    const LiveLinkPacket p = encodeLiveLink(layout, frame, 29.97, false, "Actor1");
    EXPECT_EQ(p.version, 6);
    EXPECT_EQ(p.device.rfind("facebox", 0), 0U) << p.device;
    EXPECT_LE(p.device.size(), 48U);
    EXPECT_EQ(p.subject, "Actor1");
    EXPECT_EQ(p.frame, ((10 * 60 + 20) * 60 + 30) * 60 + 15);  // the timecode's, not the camera's
    EXPECT_NEAR(p.subframe, 0.25F, 1e-4F);
    EXPECT_EQ(p.rate_num, 60);  // the timecode's rate, whatever the camera's
    EXPECT_EQ(p.rate_den, 1);
    ASSERT_EQ(p.count, 61);
    ASSERT_EQ(p.values.size(), 61U);
    EXPECT_EQ(p.values[17], 0.75F);
    EXPECT_EQ(p.values[2], 1.F);
    for (std::size_t i = 0; i < 52; ++i) EXPECT_EQ(p.values[i], clamped(frame.weights[i])) << i;
    for (std::size_t i = 52; i < 61; ++i) EXPECT_EQ(p.values[i], 0.F) << "rotation " << i;
}

// The eyes (issue 13): their channels land in the packet's eye slots by name, their yaw and
// pitch in LeftEyeYaw/Pitch and RightEyeYaw/Pitch as degrees / 180 (roll 0); mirrored, the
// eyes swap and the yaw changes sign. VMC sends the channels after the blendshapes.
TEST(LiveLinkEncoder, EyeChannelsAndAngles) {
    Layout layout = layoutOf({"jawOpen"});
    layout.eyes.push_back(EyeDef{EyeSide::Left, {}, {}, 96, 64});
    layout.eyes.push_back(EyeDef{EyeSide::Right, {}, {}, 96, 64});
    FrameResult frame = frameFor(layout);
    frame.eye_weights.assign(14, 0.0F);
    frame.eye_weights[0] = 0.9F;       // eyeBlinkLeft
    frame.eye_weights[7 + 2] = 0.4F;   // eyeLookInRight
    frame.eye_angles = {0.5F, -0.25F, 0.45F, -0.2F};  // radians: left yaw, pitch, right ...
    constexpr float kPi = 3.14159265F;
    const LiveLinkPacket p = encodeLiveLink(layout, frame, 60.0);
    EXPECT_EQ(p.values[17], clamped(frame.weights[0]));  // JawOpen
    EXPECT_EQ(p.values[0], 0.9F);                        // EyeBlinkLeft
    EXPECT_EQ(p.values[9], 0.4F);                        // EyeLookInRight
    EXPECT_NEAR(p.values[55], 0.5F / kPi, 1e-6);         // LeftEyeYaw, degrees / 180
    EXPECT_NEAR(p.values[56], -0.25F / kPi, 1e-6);
    EXPECT_EQ(p.values[57], 0.0F);                       // roll
    EXPECT_NEAR(p.values[58], 0.45F / kPi, 1e-6);
    EXPECT_NEAR(p.values[59], -0.2F / kPi, 1e-6);
    for (std::size_t i = 52; i < 55; ++i) EXPECT_EQ(p.values[i], 0.0F) << "head " << i;
    const LiveLinkPacket m = encodeLiveLink(layout, frame, 60.0, true);
    EXPECT_EQ(m.values[7], 0.9F);   // EyeBlinkRight
    EXPECT_EQ(m.values[2], 0.4F);   // EyeLookInLeft
    EXPECT_NEAR(m.values[58], -0.5F / kPi, 1e-6);  // the left eye, now the right, yaw negated
    EXPECT_NEAR(m.values[59], -0.25F / kPi, 1e-6);
    EXPECT_NEAR(m.values[55], -0.45F / kPi, 1e-6);

    auto vmc = makeFrameEncoder(outputOf(OutputType::Vmc), layout);
    Datagrams out;
    vmc->encode(frame, 60.0, out);
    expectVmcFrame(out, layout, frame, NameStyle::Camel);
}

TEST(LiveLinkEncoder, ByNameCaseInsensitiveUnknownIgnoredUnsolvedZero) {
    // Config order differs from Live Link order; one name is not ARKit's.
    const Layout layout = layoutOf({"browUpCenter", "JAWOPEN", "mouthSmileLeft", "tongueOut"});
    FrameResult frame = frameFor(layout);
    frame.weights = {0.9F, 0.5F, 0.25F, 0.125F};
    const LiveLinkPacket p = encodeLiveLink(layout, frame, 30.0);
    ASSERT_EQ(p.values.size(), 61U);
    for (std::size_t i = 0; i < 61; ++i) {
        const float want = i == 17 ? 0.5F : i == 23 ? 0.25F : i == 51 ? 0.125F : 0.F;
        EXPECT_EQ(p.values[i], want) << i;
    }
}

TEST(LiveLinkEncoder, MirrorSwapsLeftAndRight) {
    const Layout layout = layoutOf({"eyeBlinkLeft", "eyeBlinkRight", "jawOpen", "mouthLeft",
                                    "browInnerUp", "cheekSquintRight"});
    FrameResult frame = frameFor(layout);
    frame.weights = {0.8F, 0.1F, 0.5F, 0.3F, 0.6F, 0.7F};
    const LiveLinkPacket plain = encodeLiveLink(layout, frame, 30.0, false);
    const LiveLinkPacket mirrored = encodeLiveLink(layout, frame, 30.0, true);
    ASSERT_EQ(plain.values.size(), 61U);
    ASSERT_EQ(mirrored.values.size(), 61U);
    EXPECT_EQ(plain.values[0], 0.8F);  // EyeBlinkLeft
    EXPECT_EQ(plain.values[7], 0.1F);  // EyeBlinkRight
    EXPECT_EQ(mirrored.values[0], 0.1F);
    EXPECT_EQ(mirrored.values[7], 0.8F);
    EXPECT_EQ(plain.values[21], 0.3F);  // MouthLeft
    EXPECT_EQ(mirrored.values[21], 0.F);
    EXPECT_EQ(mirrored.values[22], 0.3F);  // MouthRight
    EXPECT_EQ(mirrored.values[47], 0.7F);  // CheekSquintLeft
    EXPECT_EQ(mirrored.values[48], 0.F);
    EXPECT_EQ(mirrored.values[17], 0.5F);  // no side: unchanged
    EXPECT_EQ(mirrored.values[43], 0.6F);
}

// The frame time is the frame's timecode (issue 14): frame of day, sub-frame, rate/1 at every
// timecode rate, through midnight (the last frame of the day, then 0).
TEST(LiveLinkEncoder, FrameTimeIsTheTimecode) {
    const Layout layout = layoutOf({"jawOpen"});
    FrameResult frame = frameFor(layout, 7);
    for (const int rate : {24, 25, 30, 50, 60}) {
        for (const std::int64_t ns : {std::int64_t{0}, std::int64_t{3'600'000'000'000},
                                      kNsPerDay - 1, std::int64_t{45'296'789'000'000}}) {
            frame.timecode = timecodeOfDay(ns, rate);
            const LiveLinkPacket p = encodeLiveLink(layout, frame, 59.94);
            const std::int64_t whole = ns * rate / 1'000'000'000LL;  // frames since midnight
            EXPECT_EQ(p.frame, whole) << rate << " " << ns;
            EXPECT_EQ(p.rate_num, rate);
            EXPECT_EQ(p.rate_den, 1);
            const double sub = static_cast<double>(ns * rate % 1'000'000'000LL) / 1e9;
            EXPECT_NEAR(p.subframe, sub, 1e-6) << rate << " " << ns;
            EXPECT_GE(p.subframe, 0.F);
            EXPECT_LT(p.subframe, 1.F);
        }
    }
    // A frame never stamped (offline): 00:00:00:00 at the default rate.
    const LiveLinkPacket p = encodeLiveLink(layout, frameFor(layout, 9), 0.0);
    EXPECT_EQ(p.frame, 0);
    EXPECT_EQ(p.rate_num, 30);
    EXPECT_EQ(p.rate_den, 1);
}

}  // namespace
}  // namespace facebox::net
