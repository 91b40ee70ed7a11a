// Pure decision logic of the V4L2 backend (see v4l2_logic.hpp).
#include "hal/v4l2_logic.hpp"

#include <linux/videodev2.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <system_error>

namespace facebox::v4l2 {

namespace fs = std::filesystem;

std::string controlVarName(std::string_view driver_name) {
    std::string s;
    bool pending_underscore = false;
    for (const char ch : driver_name) {
        const auto c = static_cast<unsigned char>(ch);
        // isalnum in the "C" locale, as v4l2-ctl runs: bytes >= 0x80 are separators.
        const bool alnum =
            (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
        if (alnum) {
            if (pending_underscore) s += '_';
            pending_underscore = false;
            s += static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
        } else if (!s.empty()) {
            pending_underscore = true;
        }
    }
    return s;
}

std::string_view controlAlias(std::string_view var_name) {
    // uvcvideo before Linux 5.16 named these itself; since then it uses the V4L2 core's names.
    static constexpr std::array<std::pair<std::string_view, std::string_view>, 5> kRenamed = {{
        {"exposure_auto", "auto_exposure"},
        {"exposure_absolute", "exposure_time_absolute"},
        {"white_balance_temperature_auto", "white_balance_automatic"},
        {"focus_auto", "focus_automatic_continuous"},
        {"exposure_auto_priority", "exposure_dynamic_framerate"},
    }};
    for (const auto& [old_name, new_name] : kRenamed) {
        if (var_name == old_name) return new_name;
        if (var_name == new_name) return old_name;
    }
    return {};
}

std::string fourccToString(std::uint32_t fourcc) {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        const auto c = static_cast<char>((fourcc >> (8 * i)) & 0xFF);
        s += (c >= 0x20 && c < 0x7F) ? c : '.';
    }
    while (!s.empty() && s.back() == ' ') s.pop_back();
    return s;
}

std::uint32_t fourccFromName(std::string_view name) {
    std::string upper;
    for (const char c : name) upper += static_cast<char>(c >= 'a' && c <= 'z' ? c - 32 : c);
    if (upper == "YUYV") return V4L2_PIX_FMT_YUYV;
    if (upper == "MJPG" || upper == "MJPEG") return V4L2_PIX_FMT_MJPEG;
    return 0;
}

bool FrameSizeRange::contains(std::uint32_t w, std::uint32_t h) const {
    const auto fits = [](std::uint32_t v, std::uint32_t lo, std::uint32_t hi, std::uint32_t step) {
        if (v < lo || v > hi) return false;
        return step == 0 || (v - lo) % step == 0;
    };
    return fits(w, min_width, max_width, step_width) &&
           fits(h, min_height, max_height, step_height);
}

namespace {

std::string sizeText(std::uint32_t w, std::uint32_t h) {
    return std::to_string(w) + "x" + std::to_string(h);
}

std::string rangeText(const FrameSizeRange& r) {
    if (r.discrete()) return sizeText(r.min_width, r.min_height);
    return sizeText(r.min_width, r.min_height) + ".." + sizeText(r.max_width, r.max_height);
}

std::string sizesText(const FormatDesc& f) {
    std::string s;
    for (const FrameSizeRange& r : f.sizes) s += (s.empty() ? "" : ", ") + rangeText(r);
    return s;
}

const FormatDesc* findFormat(const std::vector<FormatDesc>& offer, std::uint32_t fourcc) {
    const auto it = std::find_if(offer.begin(), offer.end(),
                                 [&](const FormatDesc& f) { return f.fourcc == fourcc; });
    return it == offer.end() ? nullptr : &*it;
}

std::string formatNames(const std::vector<FormatDesc>& offer) {
    std::string s;
    for (const FormatDesc& f : offer) s += (s.empty() ? "" : ", ") + fourccToString(f.fourcc);
    return s;
}

}  // namespace

std::string describeOffer(const std::vector<FormatDesc>& offer) {
    std::string s;
    for (const FormatDesc& f : offer) {
        if (!s.empty()) s += "; ";
        s += fourccToString(f.fourcc);
        if (!f.sizes.empty()) s += " " + sizesText(f);
    }
    return s.empty() ? "nothing" : s;
}

std::optional<std::string> checkOffered(const std::vector<FormatDesc>& offer, std::uint32_t fourcc,
                                        std::uint32_t width, std::uint32_t height,
                                        const std::string& device) {
    if (offer.empty()) return std::nullopt;
    const FormatDesc* f = findFormat(offer, fourcc);
    if (f == nullptr) {
        return fourccToString(fourcc) + " requested but " + device + " offers only " +
               formatNames(offer);
    }
    if (f->sizes.empty()) return std::nullopt;
    for (const FrameSizeRange& r : f->sizes) {
        if (r.contains(width, height)) return std::nullopt;
    }
    return device + " offers " + fourccToString(fourcc) + " at " + sizesText(*f) + ", not at " +
           sizeText(width, height);
}

std::optional<std::string> checkNegotiated(const std::vector<FormatDesc>& offer,
                                           std::uint32_t want_fourcc, std::uint32_t want_w,
                                           std::uint32_t want_h, std::uint32_t got_fourcc,
                                           std::uint32_t got_w, std::uint32_t got_h,
                                           const std::string& device) {
    if (want_fourcc == got_fourcc && want_w == got_w && want_h == got_h) return std::nullopt;
    if (want_fourcc != got_fourcc && findFormat(offer, want_fourcc) == nullptr && !offer.empty()) {
        return checkOffered(offer, want_fourcc, want_w, want_h, device);
    }
    return "asked " + device + " for " + fourccToString(want_fourcc) + " " +
           sizeText(want_w, want_h) + ", the driver set " + fourccToString(got_fourcc) + " " +
           sizeText(got_w, got_h) + " (it offers " + describeOffer(offer) + ")";
}

double fpsFromInterval(std::uint32_t numerator, std::uint32_t denominator) {
    if (numerator == 0 || denominator == 0) return 0.0;
    return static_cast<double>(denominator) / static_cast<double>(numerator);
}

std::pair<std::uint32_t, std::uint32_t> intervalFromFps(double fps) {
    if (!(fps > 0.0)) return {0, 0};
    const double rounded = std::round(fps);
    if (std::abs(fps - rounded) < 1e-6) return {1, static_cast<std::uint32_t>(rounded)};
    const double ntsc = fps * 1.001;  // 29.97 -> 30000/1001
    if (std::abs(ntsc - std::round(ntsc)) < 1e-3) {
        return {1001, static_cast<std::uint32_t>(std::round(ntsc) * 1000)};
    }
    return {1000, static_cast<std::uint32_t>(std::round(fps * 1000.0))};
}

std::string controlTypeName(std::uint32_t type) {
    switch (type) {
        case V4L2_CTRL_TYPE_INTEGER:
            return "int";
        case V4L2_CTRL_TYPE_BOOLEAN:
            return "bool";
        case V4L2_CTRL_TYPE_MENU:
            return "menu";
        case V4L2_CTRL_TYPE_INTEGER_MENU:
            return "intmenu";
        case V4L2_CTRL_TYPE_INTEGER64:
            return "int64";
        case V4L2_CTRL_TYPE_BUTTON:
            return "button";
        case V4L2_CTRL_TYPE_BITMASK:
            return "bitmask";
        case V4L2_CTRL_TYPE_STRING:
            return "str";
        case V4L2_CTRL_TYPE_CTRL_CLASS:
            return "class";
        default:
            return "compound";
    }
}

const ControlDesc* findControl(const std::vector<ControlDesc>& controls, std::string_view name) {
    const auto by = [&](std::string_view n) -> const ControlDesc* {
        for (const ControlDesc& c : controls) {
            if (c.name == n) return &c;
        }
        return nullptr;
    };
    if (const ControlDesc* c = by(name)) return c;
    const std::string_view alias = controlAlias(name);
    return alias.empty() ? nullptr : by(alias);
}

namespace {

std::string menuText(const ControlDesc& c) {
    std::string s;
    for (const auto& [index, entry] : c.menu) {
        s += (s.empty() ? "" : ", ") + std::to_string(index) + " (" + entry + ")";
    }
    return s;
}

}  // namespace

std::optional<std::string> checkControlValue(const ControlDesc& c, std::int64_t value) {
    const std::string what = c.name + " = " + std::to_string(value) + ": ";
    if ((c.flags & V4L2_CTRL_FLAG_DISABLED) != 0) return what + "the control is disabled";
    if ((c.flags & V4L2_CTRL_FLAG_READ_ONLY) != 0) return what + "the control is read-only";
    switch (c.type) {
        case V4L2_CTRL_TYPE_INTEGER:
        case V4L2_CTRL_TYPE_INTEGER64:
        case V4L2_CTRL_TYPE_BOOLEAN:
        case V4L2_CTRL_TYPE_MENU:
        case V4L2_CTRL_TYPE_INTEGER_MENU:
            break;
        default:
            return what + "a " + controlTypeName(c.type) +
                   " control cannot be set from [camera.controls]";
    }
    if (value < c.minimum || value > c.maximum) {
        return what + "out of range " + std::to_string(c.minimum) + ".." +
               std::to_string(c.maximum);
    }
    const bool menu = c.type == V4L2_CTRL_TYPE_MENU || c.type == V4L2_CTRL_TYPE_INTEGER_MENU;
    if (menu && !c.menu.empty()) {
        const bool listed = std::any_of(c.menu.begin(), c.menu.end(),
                                        [&](const auto& m) { return m.first == value; });
        if (!listed) return what + "not a menu entry; valid: " + menuText(c);
    }
    if (!menu && c.step > 1 && static_cast<std::uint64_t>(value - c.minimum) % c.step != 0) {
        return what + "not on the control's step of " + std::to_string(c.step) + " from " +
               std::to_string(c.minimum);
    }
    return std::nullopt;
}

std::string unknownControlMessage(std::string_view name, const std::vector<ControlDesc>& controls,
                                  const std::string& device, int line) {
    std::string s = "[camera.controls]";
    if (line > 0) s += " line " + std::to_string(line);
    s += ": " + device + " has no control \"" + std::string(name) + "\"";
    std::string names;
    for (const ControlDesc& c : controls) {
        if (c.type == V4L2_CTRL_TYPE_CTRL_CLASS) continue;
        names += (names.empty() ? "" : ", ") + c.name;
    }
    s += names.empty() ? "; it has no controls" : "; its controls are: " + names;
    return s;
}

CameraControl toCameraControl(const ControlDesc& c, std::optional<std::int64_t> value) {
    CameraControl out;
    out.name = c.name;
    out.label = c.label;
    out.type = controlTypeName(c.type);
    out.minimum = c.minimum;
    out.maximum = c.maximum;
    out.step = static_cast<std::int64_t>(c.step);
    out.default_value = c.default_value;
    out.value = value;
    out.read_only = (c.flags & V4L2_CTRL_FLAG_READ_ONLY) != 0;
    out.inactive = (c.flags & V4L2_CTRL_FLAG_INACTIVE) != 0;
    for (const auto& [index, entry] : c.menu)
        out.menu.push_back(std::to_string(index) + ": " + entry);
    return out;
}

std::string toString(UsbId id) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "%04x:%04x", id.vendor, id.product);
    return buf;
}

bool parseHex16(std::string_view s, std::uint16_t& out) {
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.remove_suffix(1);
    if (s.empty() || s.size() > 4) return false;
    unsigned v = 0;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), v, 16);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return false;
    out = static_cast<std::uint16_t>(v);
    return true;
}

std::string readSmallFile(const fs::path& p) {
    std::ifstream in(p);
    std::string s;
    std::getline(in, s);
    return s;
}

std::optional<V4l2Source> parseV4l2Source(const std::string& spec, std::string& error) {
    if (spec.rfind("v4l2:", 0) != 0) {
        error = "'" + spec + "' is not a v4l2: source";
        return std::nullopt;
    }
    const std::string body = spec.substr(5);
    V4l2Source out;
    if (body.rfind("usb:", 0) == 0) {
        const std::string ids = body.substr(4);
        const auto colon = ids.find(':');
        UsbId id;
        if (colon == std::string::npos ||
            !parseHex16(std::string_view(ids).substr(0, colon), id.vendor) ||
            !parseHex16(std::string_view(ids).substr(colon + 1), id.product)) {
            error =
                "bad source '" + spec + "': expected v4l2:usb:VID:PID in hex (v4l2:usb:046d:0825)";
            return std::nullopt;
        }
        out.usb = id;
        return out;
    }
    if (body.empty()) {
        error = "bad source '" + spec + "': expected v4l2:/dev/videoN or v4l2:usb:VID:PID";
        return std::nullopt;
    }
    out.path = body.front() == '/' ? body : "/dev/" + body;
    return out;
}

namespace {

// video0, video12, ... sorted by number; other names (v4l-subdev0, ...) are skipped.
std::vector<std::pair<int, std::string>> videoNodes(const fs::path& dir) {
    std::vector<std::pair<int, std::string>> nodes;
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
        const std::string name = e.path().filename().string();
        if (name.rfind("video", 0) != 0) continue;
        int n = 0;
        const auto r = std::from_chars(name.data() + 5, name.data() + name.size(), n);
        if (r.ec != std::errc() || r.ptr != name.data() + name.size()) continue;
        nodes.emplace_back(n, name);
    }
    std::sort(nodes.begin(), nodes.end());
    return nodes;
}

// The USB id of the first ancestor of `device` (inside `root`) that has one.
std::optional<UsbId> usbIdAbove(const fs::path& device, const fs::path& root) {
    const std::optional<fs::path> dir = usbDeviceDirAbove(device, root);
    UsbId id;
    if (dir && parseHex16(readSmallFile(*dir / "idVendor"), id.vendor) &&
        parseHex16(readSmallFile(*dir / "idProduct"), id.product)) {
        return id;
    }
    return std::nullopt;
}

}  // namespace

std::optional<fs::path> usbDeviceDirAbove(const fs::path& device, const fs::path& root) {
    const std::string root_text = root.string();
    for (fs::path p = device;
         p.string().size() > root_text.size() && p.string().rfind(root_text, 0) == 0;
         p = p.parent_path()) {
        if (fs::exists(p / "idVendor") && fs::exists(p / "idProduct")) return p;
    }
    return std::nullopt;
}

std::optional<std::string> findUsbVideoNode(const fs::path& sysfs_root, const fs::path& dev_root,
                                            UsbId id, std::string& error) {
    const fs::path dir = sysfs_root / "class" / "video4linux";
    std::error_code ec;
    const fs::path root = fs::canonical(sysfs_root, ec);
    if (ec || !fs::is_directory(dir)) {
        error = "no USB camera " + toString(id) + ": no V4L2 devices at all (" + dir.string() + ")";
        return std::nullopt;
    }
    std::string seen;
    for (const auto& [number, name] : videoNodes(dir)) {
        const fs::path node = dir / name;
        const std::string index = readSmallFile(node / "index");
        if (!index.empty() && index != "0") continue;  // not the node streaming the picture
        const fs::path device = fs::canonical(node / "device", ec);
        if (ec) continue;
        const std::optional<UsbId> found = usbIdAbove(device, root);
        seen +=
            (seen.empty() ? "" : ", ") + name + " (" + (found ? toString(*found) : "not USB") + ")";
        if (found && found->vendor == id.vendor && found->product == id.product) {
            return (dev_root / name).string();
        }
    }
    error = "no USB camera " + toString(id) + " is plugged in";
    error += seen.empty() ? " (no V4L2 capture nodes)" : " (V4L2 nodes: " + seen + ")";
    return std::nullopt;
}

std::int64_t frameTimestampNs(std::uint32_t buffer_flags, std::int64_t sec, std::int64_t usec,
                              std::int64_t now_ns, bool& from_kernel) {
    const bool monotonic =
        (buffer_flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    from_kernel = monotonic && (sec != 0 || usec != 0);
    if (!from_kernel) return now_ns;
    return sec * 1'000'000'000LL + usec * 1'000LL;
}

CameraErrorKind errnoKind(int err) {
    switch (err) {
        case ENOENT:
        case ENODEV:
        case ENXIO:
            return CameraErrorKind::NoDevice;
        case EBUSY:
            return CameraErrorKind::Busy;
        case ETIMEDOUT:
            return CameraErrorKind::Timeout;
        default:
            return CameraErrorKind::Io;
    }
}

bool errnoMeansLost(int err) {
    // Anything but "nothing yet" is handled the same way: close, and reopen from scratch.
    // ENODEV (unregistered node) and EIO (vb2 queue error after a disconnect) are the usual
    // ones; EPIPE, EINVAL or others mean the stream is broken just as surely.
    return err != EAGAIN && err != EWOULDBLOCK && err != EINTR;
}

}  // namespace facebox::v4l2
