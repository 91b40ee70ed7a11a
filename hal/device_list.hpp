// What `facebox devices` lists (SPEC section 2): every V4L2 node with what it offers (formats,
// frame sizes, frame rates) and the camera.source line that selects it, and every GPIO chip
// with its lines. Read-only: nodes are opened non-blocking, queried and closed; no format is
// set and no line is requested, so listing is safe while the daemon is running.
//
// libcamera cameras and USB devices are listed by their own backends (libcamera_camera.hpp,
// usb_camera.hpp). The describe*() functions give the human-readable text; the command adds
// the JSON.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "hal/usb_camera.hpp"
#include "hal/v4l2_camera.hpp"
#include "hal/v4l2_logic.hpp"

namespace facebox {

// ---- V4L2 ----------------------------------------------------------------------------------

// One VIDIOC_ENUM_FRAMESIZES entry with its VIDIOC_ENUM_FRAMEINTERVALS answer.
struct V4l2FrameSize {
    v4l2::FrameSizeRange size;  // discrete (size.discrete()), stepwise or continuous
    bool continuous = false;    // a range with step 1 that the driver called continuous
    std::vector<double> fps;    // discrete intervals as frame rates, in the driver's order
    // Stepwise or continuous intervals: the frame rate range (min_fps < max_fps).
    double min_fps = 0.0;
    double max_fps = 0.0;
    [[nodiscard]] bool fpsRange() const { return max_fps > 0.0; }
};

struct V4l2FormatInfo {
    std::uint32_t fourcc = 0;
    std::string name;                  // "YUYV"
    std::string description;           // the driver's, "YUYV 4:2:2"
    std::vector<V4l2FrameSize> sizes;  // empty: the driver does not enumerate them
};

struct V4l2NodeInfo {
    std::string path;   // /dev/video0
    std::string error;  // why it could not be opened or queried; nothing below is set then
    std::string driver, card, bus_info;
    std::uint32_t device_caps = 0;  // V4L2_CAP_*
    bool capture = false;           // single-planar video capture with streaming I/O
    std::string kind;               // "capture", "metadata, not a capture node", ... (see nodeKind)
    std::vector<V4l2FormatInfo> formats;  // capture nodes only
    std::optional<UsbDeviceInfo> usb;     // the USB device the node belongs to, from sysfs
    std::string source;                   // camera.source selecting it; capture nodes only
};

// Every <dev_root>/videoN, in numeric order. VIDIOC_QUERYCAP on each; for capture nodes also
// formats, sizes and frame rates. The USB id and whether v4l2:usb:VID:PID selects this node
// come from <sysfs_root>/class/video4linux (usbInfoForVideoNode). Never throws; a node that fails
// is listed with its error (EACCES: "permission denied — add the user to group video").
std::vector<V4l2NodeInfo> listV4l2Nodes(V4l2Sys& sys, const std::string& dev_root = "/dev",
                                        const std::string& sysfs_root = "/sys");

// "30", "29.97", "7.5".
std::string fpsText(double fps);
// The node's header line and indented detail lines, each ending in '\n':
//   /dev/video0  uvcvideo  "HD Webcam C615"  usb-0000:00:14.0-1  [USB 046d:082c, 480 Mbit/s (high)]
//     YUYV 1280x720 @ 30, 15 fps
//     source = "v4l2:usb:046d:082c"
std::string describeV4l2Node(const V4l2NodeInfo& node);

// ---- GPIO ----------------------------------------------------------------------------------

struct GpioLineInfo {
    unsigned offset = 0;
    std::string name;      // "unnamed" when the line has none
    std::string consumer;  // who requested it; empty if free
    bool used = false;
    bool output = false;  // direction
    bool active_low = false;
};

struct GpioChipInfo {
    std::string path;   // /dev/gpiochip0
    std::string name;   // gpiochip0
    std::string label;  // pinctrl-bcm2711
    std::string error;  // could not be opened (lines empty)
    unsigned line_count = 0;
    std::vector<GpioLineInfo> lines;
};

// Every /dev/gpiochipN in numeric order, through libgpiod. No chips is an empty list (not an
// error); `error` is set only if /dev itself cannot be read. A chip that cannot be opened is
// listed with its error.
std::vector<GpioChipInfo> listGpioChips(std::string& error);

// "gpiochip0  [pinctrl-bcm2711]  58 lines" then one indented line per GPIO line:
//   "  17  GPIO17  input" / "  18  GPIO18  output  used by \"facebox\"".
std::string describeGpioChip(const GpioChipInfo& chip);

}  // namespace facebox
