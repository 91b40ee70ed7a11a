// USB around the cameras (libusb-1.0 and sysfs): what a V4L2 node is on the bus (vendor,
// product, serial, speed, port) for status and `facebox devices`; hotplug events that make
// the CameraManager retry at once instead of at its next 1 s tick; and a USB reset for a
// camera that stopped sending frames, with the policy that decides when.
//
// Threads: UsbHotplug runs libusb's event loop on a thread of its own and calls the user's
// function there. Everything else is a plain call on the caller's thread; resetUsbDevice and
// listUsbVideoDevices make their own short-lived libusb context. No libusb type leaks out of
// this header (hal/camera.hpp includes it for CameraInfo::usb).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace facebox {

struct UsbDeviceInfo {
    std::uint16_t vendor_id = 0;
    std::uint16_t product_id = 0;
    std::string manufacturer;  // "" if the device has no such string
    std::string product;
    std::string serial;
    std::string speed;      // "480 Mbit/s (high)", "5000 Mbit/s (super)"; "" if unknown
    int bus = 0;            // busnum: /dev/bus/usb/BBB/...
    int address = 0;        // devnum: .../DDD
    std::string port_path;  // "1-1.2": bus 1, root port 1, hub port 2
};

// "480" (sysfs `speed`, in Mbit/s) -> "480 Mbit/s (high)"; unknown rates without the name.
std::string usbSpeedText(const std::string& mbit);

// The USB device behind a V4L2 node: <sysfs>/class/video4linux/videoN/device (a link to the
// interface uvcvideo bound, .../usb1/1-1/1-1:1.0) is followed up to the USB device directory
// (.../usb1/1-1, the one with idVendor, idProduct, busnum, devnum). nullopt for nodes not on
// USB (vivid, CSI) or not in sysfs. `dev_path` is "/dev/videoN" (only its name is used).
std::optional<UsbDeviceInfo> usbInfoForVideoNode(const std::string& dev_path,
                                                 const std::string& sysfs_root = "/sys");

// Every USB video class device on the machine (see isUvc in usb_camera.cpp), through libusb;
// the strings come from sysfs (the kernel read them at enumeration), from the device itself
// only if sysfs has none. Empty with `error` set when libusb cannot start (no usbfs).
std::vector<UsbDeviceInfo> listUsbVideoDevices(std::string& error);

// ---- hotplug -------------------------------------------------------------------------------

struct UsbEvent {
    bool arrived = false;  // false: it left
    std::uint16_t vendor_id = 0;
    std::uint16_t product_id = 0;
    int bus = 0;
    int address = 0;
    // The second notice of an arrival, ~300 ms after the first: uvcvideo needs a moment to
    // create /dev/videoN, so an open right on arrival may still find nothing. Poke again on
    // it; log only the first.
    bool repeat = false;
};

// libusb hotplug, filtered to UVC cameras (or to the configured vid:pid). The daemon calls
// CameraManager::poke() from on_event; keep it that cheap, it runs on the libusb thread.
class UsbHotplug {
  public:
    // nullptr and `warning` set when libusb cannot start or has no hotplug support here (no
    // usbfs, no udev/netlink): the manager's 1 s retry is then the only way back.
    static std::unique_ptr<UsbHotplug> start(
        std::optional<std::pair<std::uint16_t, std::uint16_t>> filter,
        std::function<void(const UsbEvent&)> on_event, std::string& warning);
    // Stops the event thread (within ~100 ms) and closes libusb.
    ~UsbHotplug();
    UsbHotplug(const UsbHotplug&) = delete;
    UsbHotplug& operator=(const UsbHotplug&) = delete;

    struct Impl;

  private:
    explicit UsbHotplug(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

// ---- reset ---------------------------------------------------------------------------------

// USBDEVFS_RESET through libusb on the device at dev.bus / dev.address. The kernel unbinds
// and rebinds uvcvideo, so /dev/videoN goes away and comes back (possibly under another
// number: v4l2:usb:VID:PID follows it). Call it with the camera closed. False with `error`
// saying why (no write access to /dev/bus/usb/BBB/DDD, gone, ...).
bool resetUsbDevice(const UsbDeviceInfo& dev, std::string& error);

// When a camera that keeps timing out gets a USB reset before its reopen: after
// `timeouts_before_reset` frame timeouts in a row (no frame in between), at most once per
// `min_interval_ns`. Pure: the caller passes the clock.
class UsbResetPolicy {
  public:
    explicit UsbResetPolicy(int timeouts_before_reset = 2,
                            std::int64_t min_interval_ns = 60'000'000'000LL);
    // A frame timeout at `now_ns`. True: reset now (the count starts over).
    bool onTimeout(std::int64_t now_ns);
    // A frame arrived: the camera works, consecutive timeouts back to 0.
    void onFrames() { consecutive_ = 0; }
    [[nodiscard]] int consecutiveTimeouts() const { return consecutive_; }

  private:
    int threshold_;
    std::int64_t min_interval_ns_;
    int consecutive_ = 0;
    std::optional<std::int64_t> last_reset_ns_;
};

}  // namespace facebox
