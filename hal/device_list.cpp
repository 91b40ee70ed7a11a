// `facebox devices`: V4L2 nodes through the V4l2Sys seam, GPIO chips through libgpiod 1.6.
// Listing only queries; nothing is configured or requested. See device_list.hpp.
#include "hal/device_list.hpp"

#include <fcntl.h>
#include <gpiod.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <utility>

namespace facebox {

namespace fs = std::filesystem;
using v4l2::FrameSizeRange;
using v4l2::UsbId;

namespace {

// <dir>/<prefix>N by N: video2 before video10. Other names (v4l-subdev0, ...) are skipped.
std::vector<std::pair<int, std::string>> numberedNodes(const fs::path& dir, std::string_view prefix,
                                                       std::error_code& ec) {
    std::vector<std::pair<int, std::string>> nodes;
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
        const std::string name = e.path().filename().string();
        if (name.size() <= prefix.size() || name.rfind(prefix, 0) != 0) continue;
        int n = 0;
        const char* end = name.data() + name.size();
        const auto r = std::from_chars(name.data() + prefix.size(), end, n);
        if (r.ec != std::errc() || r.ptr != end) continue;
        nodes.emplace_back(n, name);
    }
    std::sort(nodes.begin(), nodes.end());
    return nodes;
}

std::string permissionText(int err, const char* group) {
    if (err == EACCES || err == EPERM) {
        return std::string("permission denied — add the user to group ") + group;
    }
    return std::strerror(err);
}

// ---- V4L2 ----------------------------------------------------------------------------------

// Closes the node on every path out of describing it.
class NodeFd {
  public:
    NodeFd(V4l2Sys& sys, int fd) : sys_(sys), fd_(fd) {}
    ~NodeFd() {
        if (fd_ >= 0) sys_.close(fd_);
    }
    NodeFd(const NodeFd&) = delete;
    NodeFd& operator=(const NodeFd&) = delete;
    // ioctl, retried on EINTR. Returns 0 or the errno.
    int ioctl(unsigned long request, void* arg) {
        for (;;) {
            if (sys_.ioctl(fd_, request, arg) == 0) return 0;
            if (errno != EINTR) return errno;
        }
    }

  private:
    V4l2Sys& sys_;
    int fd_;
};

std::string nodeKind(std::uint32_t caps) {
    if ((caps & (V4L2_CAP_VIDEO_M2M | V4L2_CAP_VIDEO_M2M_MPLANE)) != 0) {
        return "memory-to-memory (codec or scaler), not a camera";
    }
    if ((caps & V4L2_CAP_VIDEO_CAPTURE) != 0) {
        return (caps & V4L2_CAP_STREAMING) != 0 ? "capture"
                                                : "capture without streaming I/O (not usable)";
    }
    if ((caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0) {
        return "multi-planar capture (not supported by v4l2:; use libcamera:)";
    }
    if ((caps & V4L2_CAP_META_CAPTURE) != 0) return "metadata, not a capture node";
    if ((caps & (V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_VIDEO_OUTPUT_MPLANE)) != 0) {
        return "output, not a capture node";
    }
    return "not a capture node";
}

void enumerateIntervals(NodeFd& node, std::uint32_t fourcc, V4l2FrameSize& out) {
    for (std::uint32_t i = 0;; ++i) {
        v4l2_frmivalenum iv{};
        iv.index = i;
        iv.pixel_format = fourcc;
        iv.width = out.size.min_width;
        iv.height = out.size.min_height;
        if (node.ioctl(VIDIOC_ENUM_FRAMEINTERVALS, &iv) != 0) return;
        if (iv.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
            const double fps =
                v4l2::fpsFromInterval(iv.discrete.numerator, iv.discrete.denominator);
            if (fps > 0.0) out.fps.push_back(fps);
            continue;
        }
        // The shortest interval is the highest rate.
        out.max_fps = v4l2::fpsFromInterval(iv.stepwise.min.numerator, iv.stepwise.min.denominator);
        out.min_fps = v4l2::fpsFromInterval(iv.stepwise.max.numerator, iv.stepwise.max.denominator);
        return;  // stepwise and continuous have exactly one entry
    }
}

std::vector<V4l2FrameSize> enumerateSizes(NodeFd& node, std::uint32_t fourcc) {
    std::vector<V4l2FrameSize> sizes;
    for (std::uint32_t i = 0;; ++i) {
        v4l2_frmsizeenum fs{};
        fs.index = i;
        fs.pixel_format = fourcc;
        if (node.ioctl(VIDIOC_ENUM_FRAMESIZES, &fs) != 0) break;
        V4l2FrameSize size;
        if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
            size.size = FrameSizeRange::exact(fs.discrete.width, fs.discrete.height);
            enumerateIntervals(node, fourcc, size);
            sizes.push_back(std::move(size));
            continue;
        }
        const auto& s = fs.stepwise;
        size.continuous = fs.type == V4L2_FRMSIZE_TYPE_CONTINUOUS;
        size.size = {s.min_width,  s.max_width,  size.continuous ? 1 : s.step_width,
                     s.min_height, s.max_height, size.continuous ? 1 : s.step_height};
        sizes.push_back(std::move(size));
        break;  // stepwise and continuous have exactly one entry
    }
    return sizes;
}

std::vector<V4l2FormatInfo> enumerateFormats(NodeFd& node) {
    std::vector<V4l2FormatInfo> formats;
    for (std::uint32_t i = 0;; ++i) {
        v4l2_fmtdesc fd{};
        fd.index = i;
        fd.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (node.ioctl(VIDIOC_ENUM_FMT, &fd) != 0) break;
        V4l2FormatInfo f;
        f.fourcc = fd.pixelformat;
        f.name = v4l2::fourccToString(fd.pixelformat);
        f.description = reinterpret_cast<const char*>(fd.description);
        f.sizes = enumerateSizes(node, fd.pixelformat);
        formats.push_back(std::move(f));
    }
    return formats;
}

V4l2NodeInfo describeNode(V4l2Sys& sys, const fs::path& dev_root, const fs::path& sysfs_root,
                          const std::string& name) {
    V4l2NodeInfo info;
    info.path = (dev_root / name).string();
    const int fd = sys.open(info.path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        info.error = permissionText(errno, "video");
        return info;
    }
    NodeFd node(sys, fd);
    v4l2_capability cap{};
    if (const int err = node.ioctl(VIDIOC_QUERYCAP, &cap); err != 0) {
        info.error = err == ENOTTY ? "not a V4L2 device"
                                   : std::string("VIDIOC_QUERYCAP: ") + std::strerror(err);
        return info;
    }
    info.driver = reinterpret_cast<const char*>(cap.driver);
    info.card = reinterpret_cast<const char*>(cap.card);
    info.bus_info = reinterpret_cast<const char*>(cap.bus_info);
    info.device_caps =
        (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0 ? cap.device_caps : cap.capabilities;
    info.kind = nodeKind(info.device_caps);
    info.capture = info.kind == "capture";
    info.usb = usbInfoForVideoNode(info.path, sysfs_root.string());
    if (!info.capture) return info;
    info.formats = enumerateFormats(node);
    // v4l2:usb:VID:PID survives re-enumeration, but picks the first of identical cameras.
    info.source = "v4l2:" + info.path;
    if (info.usb) {
        const UsbId id{info.usb->vendor_id, info.usb->product_id};
        std::string error;
        const auto chosen = v4l2::findUsbVideoNode(sysfs_root, dev_root, id, error);
        if (chosen && *chosen == info.path) info.source = "v4l2:usb:" + v4l2::toString(id);
    }
    return info;
}

std::string sizeText(const V4l2FrameSize& s) {
    const FrameSizeRange& r = s.size;
    const auto wh = [](std::uint32_t w, std::uint32_t h) {
        return std::to_string(w) + "x" + std::to_string(h);
    };
    if (r.discrete()) return wh(r.min_width, r.min_height);
    std::string text = wh(r.min_width, r.min_height) + ".." + wh(r.max_width, r.max_height);
    if (s.continuous) return text + " (any size)";
    return text + " (step " + wh(r.step_width, r.step_height) + ")";
}

std::string ratesText(const V4l2FrameSize& s) {
    if (s.fpsRange()) return " @ " + fpsText(s.min_fps) + "-" + fpsText(s.max_fps) + " fps";
    if (s.fps.empty()) return "";
    std::string text = " @ ";
    for (std::size_t i = 0; i < s.fps.size(); ++i) text += (i ? ", " : "") + fpsText(s.fps[i]);
    return text + " fps";
}

}  // namespace

std::vector<V4l2NodeInfo> listV4l2Nodes(V4l2Sys& sys, const std::string& dev_root,
                                        const std::string& sysfs_root) {
    std::vector<V4l2NodeInfo> nodes;
    std::error_code ec;
    for (const auto& [number, name] : numberedNodes(dev_root, "video", ec)) {
        nodes.push_back(describeNode(sys, dev_root, sysfs_root, name));
    }
    return nodes;
}

std::string fpsText(double fps) {
    char buf[32];
    if (std::abs(fps - std::round(fps)) < 1e-6) {
        std::snprintf(buf, sizeof buf, "%.0f", fps);
        return buf;
    }
    std::snprintf(buf, sizeof buf, "%.2f", fps);
    std::string s = buf;
    while (s.back() == '0') s.pop_back();  // "7.50" -> "7.5"
    return s;
}

std::string describeV4l2Node(const V4l2NodeInfo& node) {
    if (!node.error.empty()) return node.path + "  " + node.error + "\n";
    std::string text = node.path + "  " + node.driver + "  \"" + node.card + "\"  " + node.bus_info;
    if (node.usb) {
        text += "  [USB " + v4l2::toString({node.usb->vendor_id, node.usb->product_id});
        text += node.usb->speed.empty() ? "]" : ", " + node.usb->speed + "]";
    }
    text += "\n";
    if (!node.capture) return text + "  " + node.kind + "\n";
    if (node.formats.empty()) text += "  no formats enumerated\n";
    for (const V4l2FormatInfo& f : node.formats) {
        if (f.sizes.empty()) text += "  " + f.name + " (sizes not enumerated)\n";
        for (const V4l2FrameSize& s : f.sizes) {
            text += "  " + f.name + " " + sizeText(s) + ratesText(s) + "\n";
        }
    }
    return text + "  source = \"" + node.source + "\"\n";
}

// ---- GPIO (libgpiod 1.6) ---------------------------------------------------------------------
// Every libgpiod call of this file is in this section. On libgpiod 2.x this is a small change:
// gpiod_chip_get_info() for name, label and line count, and gpiod_chip_get_line_info() per
// offset (gpiod_line_info_get_name / _get_consumer / _is_used / _get_direction /
// _is_active_low, then gpiod_line_info_free); no line objects are requested either way.
// gpiod_chip_iter is not used: in 1.6 one chip that cannot be opened fails the whole iterator.

std::vector<GpioChipInfo> listGpioChips(std::string& error) {
    std::vector<GpioChipInfo> chips;
    std::error_code ec;
    const auto names = numberedNodes("/dev", "gpiochip", ec);
    if (ec) {
        error = "/dev: " + ec.message();
        return chips;
    }
    for (const auto& [number, name] : names) {
        GpioChipInfo info;
        info.path = "/dev/" + name;
        info.name = name;
        gpiod_chip* chip = gpiod_chip_open(info.path.c_str());
        if (chip == nullptr) {
            info.error = permissionText(errno, "gpio");
            chips.push_back(std::move(info));
            continue;
        }
        info.name = gpiod_chip_name(chip);
        info.label = gpiod_chip_label(chip);
        info.line_count = gpiod_chip_num_lines(chip);
        for (unsigned offset = 0; offset < info.line_count; ++offset) {
            GpioLineInfo line;
            line.offset = offset;
            gpiod_line* l = gpiod_chip_get_line(chip, offset);  // owned by the chip
            if (l == nullptr) {
                line.name = std::string("unreadable: ") + std::strerror(errno);
                info.lines.push_back(std::move(line));
                continue;
            }
            const char* line_name = gpiod_line_name(l);
            line.name = line_name != nullptr && *line_name != '\0' ? line_name : "unnamed";
            const char* consumer = gpiod_line_consumer(l);
            line.consumer = consumer != nullptr ? consumer : "";
            line.used = gpiod_line_is_used(l);
            line.output = gpiod_line_direction(l) == GPIOD_LINE_DIRECTION_OUTPUT;
            line.active_low = gpiod_line_active_state(l) == GPIOD_LINE_ACTIVE_STATE_LOW;
            info.lines.push_back(std::move(line));
        }
        gpiod_chip_close(chip);
        chips.push_back(std::move(info));
    }
    return chips;
}

// ---- end of libgpiod -------------------------------------------------------------------------

std::string describeGpioChip(const GpioChipInfo& chip) {
    if (!chip.error.empty()) return chip.path + "  " + chip.error + "\n";
    std::string text = chip.name + "  [" + chip.label + "]  " + std::to_string(chip.line_count) +
                       (chip.line_count == 1 ? " line\n" : " lines\n");
    for (const GpioLineInfo& l : chip.lines) {
        char offset[16];
        std::snprintf(offset, sizeof offset, "%4u", l.offset);
        text += std::string(offset) + "  " + l.name + "  " + (l.output ? "output" : "input");
        if (l.active_low) text += "  active-low";
        if (l.used) {
            text += l.consumer.empty() ? "  used" : "  used by \"" + l.consumer + "\"";
        }
        text += "\n";
    }
    return text;
}

}  // namespace facebox
