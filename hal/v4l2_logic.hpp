// The V4L2 backend's decisions, kept apart from the ioctls so they are unit-testable without a
// device: control names as `v4l2-ctl` prints them, checking a requested format against what a
// driver enumerated, the error texts a stage hand reads, resolving `usb:VID:PID` through sysfs
// (over a root directory tests can fake), and kernel timestamps.
//
// Nothing here opens a device or logs. Numbers are V4L2's own (fourcc codes, control types and
// flags from linux/videodev2.h) so the backend passes them through unchanged.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "hal/camera.hpp"

namespace facebox::v4l2 {

// ---- names -------------------------------------------------------------------------------

// The name `v4l2-ctl --list-ctrls` prints for a driver's control name (v4l-utils' name2var):
// ASCII letters and digits lower-cased, every run of other characters between two of them
// becomes one '_', leading and trailing ones are dropped.
// "White Balance Temperature, Auto" -> "white_balance_temperature_auto".
std::string controlVarName(std::string_view driver_name);

// The other name of a control Linux renamed (uvcvideo took the standard V4L2 names in 5.x):
// "exposure_absolute" <-> "exposure_time_absolute", "exposure_auto" <-> "auto_exposure", ...
// so a config written against either kernel works. Empty if the name has no alias.
std::string_view controlAlias(std::string_view var_name);

std::string fourccToString(std::uint32_t fourcc);  // 'YUYV' -> "YUYV"
// "YUYV" / "MJPG" (config spelling, case-insensitive; "MJPEG" accepted) -> fourcc; 0 if unknown.
std::uint32_t fourccFromName(std::string_view name);

// ---- formats -----------------------------------------------------------------------------

// One VIDIOC_ENUM_FRAMESIZES entry: discrete (min == max, step 0) or a stepwise range.
struct FrameSizeRange {
    std::uint32_t min_width = 0, max_width = 0, step_width = 0;
    std::uint32_t min_height = 0, max_height = 0, step_height = 0;
    [[nodiscard]] bool discrete() const {
        return min_width == max_width && min_height == max_height;
    }
    [[nodiscard]] bool contains(std::uint32_t w, std::uint32_t h) const;
    static FrameSizeRange exact(std::uint32_t w, std::uint32_t h) { return {w, w, 0, h, h, 0}; }
};

// One VIDIOC_ENUM_FMT entry with its frame sizes (empty: the driver does not enumerate them).
struct FormatDesc {
    std::uint32_t fourcc = 0;
    std::string description;
    std::vector<FrameSizeRange> sizes;
};

// "YUYV 640x480, 1280x720; MJPG 1920x1080" (ranges as "16x16..1920x1080").
std::string describeOffer(const std::vector<FormatDesc>& offer);

// Before VIDIOC_S_FMT: is (fourcc, width, height) in the enumeration? nullopt if yes, or if
// the driver enumerates nothing for it (then only S_FMT's answer can tell); else the message,
// e.g. "MJPG requested but /dev/video0 offers only YUYV" or
// "/dev/video0 offers MJPG at 640x480, 1920x1080, not at 1280x720".
std::optional<std::string> checkOffered(const std::vector<FormatDesc>& offer, std::uint32_t fourcc,
                                        std::uint32_t width, std::uint32_t height,
                                        const std::string& device);

// After VIDIOC_S_FMT: the driver answers with what it will really do. nullopt if that is
// what was asked, else the message naming both and what the device offers.
std::optional<std::string> checkNegotiated(const std::vector<FormatDesc>& offer,
                                           std::uint32_t want_fourcc, std::uint32_t want_w,
                                           std::uint32_t want_h, std::uint32_t got_fourcc,
                                           std::uint32_t got_w, std::uint32_t got_h,
                                           const std::string& device);

// timeperframe (seconds per frame as numerator/denominator) -> frames per second; 0 if unset.
double fpsFromInterval(std::uint32_t numerator, std::uint32_t denominator);
// frames per second -> timeperframe, exact for integral and NTSC-style (29.97) rates.
std::pair<std::uint32_t, std::uint32_t> intervalFromFps(double fps);

// ---- controls ----------------------------------------------------------------------------

// One VIDIOC_QUERY_EXT_CTRL entry (menus filled from VIDIOC_QUERYMENU).
struct ControlDesc {
    std::uint32_t id = 0;
    std::string label;       // the driver's name
    std::string name;        // controlVarName(label)
    std::uint32_t type = 0;  // V4L2_CTRL_TYPE_*
    std::int64_t minimum = 0;
    std::int64_t maximum = 0;
    std::uint64_t step = 1;
    std::int64_t default_value = 0;
    std::uint32_t flags = 0;                                 // V4L2_CTRL_FLAG_*
    std::vector<std::pair<std::int64_t, std::string>> menu;  // valid index -> entry name
};

std::string controlTypeName(std::uint32_t type);  // "int", "bool", "menu", ...
// A control by its v4l2-ctl name, or by that name's alias. nullptr if neither is there.
const ControlDesc* findControl(const std::vector<ControlDesc>& controls, std::string_view name);
// Can `value` be set on this control? nullopt if yes, else why not (range, step, menu entry,
// read-only, a type config values cannot express).
std::optional<std::string> checkControlValue(const ControlDesc& control, std::int64_t value);
// "[camera.controls] line 12: /dev/video0 has no control "foo"; its controls are: ..."
std::string unknownControlMessage(std::string_view name, const std::vector<ControlDesc>& controls,
                                  const std::string& device, int line);
// The interface's view of a control (for CameraInfo), with `value` when known.
CameraControl toCameraControl(const ControlDesc& control, std::optional<std::int64_t> value);

// ---- device selection --------------------------------------------------------------------

struct UsbId {
    std::uint16_t vendor = 0;
    std::uint16_t product = 0;
};
std::string toString(UsbId id);  // "046d:0825"

// camera.source "v4l2:/dev/video0" or "v4l2:usb:046d:0825".
struct V4l2Source {
    std::string path;          // set for a device node
    std::optional<UsbId> usb;  // set for usb:VID:PID
};
// The parsed source, or nullopt with `error` set.
std::optional<V4l2Source> parseV4l2Source(const std::string& spec, std::string& error);

// sysfs helpers (shared with hal/usb_camera). The first line of a small file such as a sysfs
// attribute, without its newline; "" if it cannot be read.
std::string readSmallFile(const std::filesystem::path& p);
// "046d" (a trailing newline or spaces allowed) -> 0x046d; false unless 1-4 hex digits.
bool parseHex16(std::string_view s, std::uint16_t& out);
// The USB device directory (the one holding idVendor and idProduct, e.g. .../usb1/1-1) at or
// above `device`, a canonical sysfs path, without leaving the canonical sysfs `root`. nullopt
// for a device not on USB (vivid, CSI, a PCI capture card).
std::optional<std::filesystem::path> usbDeviceDirAbove(const std::filesystem::path& device,
                                                       const std::filesystem::path& root);

// The capture node of the USB device VID:PID: scans <sysfs>/class/video4linux/video*, follows
// each node's `device` link up to the USB device directory holding idVendor/idProduct, keeps
// nodes whose `index` is 0 (uvcvideo's second node per camera is metadata) and returns
// <dev_root>/videoN of the lowest N. nullopt with `error` set if none matches.
std::optional<std::string> findUsbVideoNode(const std::filesystem::path& sysfs_root,
                                            const std::filesystem::path& dev_root, UsbId id,
                                            std::string& error);

// ---- runtime -----------------------------------------------------------------------------

// A dequeued buffer's capture time in CLOCK_MONOTONIC ns: the kernel's stamp when the buffer
// says it is monotonic (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) and non-zero, else `now_ns` (the
// dequeue time; v4l2loopback passes through whatever its producer wrote).
std::int64_t frameTimestampNs(std::uint32_t buffer_flags, std::int64_t sec, std::int64_t usec,
                              std::int64_t now_ns, bool& from_kernel);

// The error kind for an errno from open() or an ioctl.
CameraErrorKind errnoKind(int err);
// True for the errnos that mean the device went away or failed mid-stream: the camera is Lost.
bool errnoMeansLost(int err);

}  // namespace facebox::v4l2
