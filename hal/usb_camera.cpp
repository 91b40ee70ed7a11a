// USB around the cameras: sysfs lookups, libusb hotplug, reset and listing (see usb_camera.hpp).
#include "hal/usb_camera.hpp"

#include <libusb.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <set>
#include <system_error>
#include <thread>
#include <tuple>

#include "hal/v4l2_logic.hpp"

namespace facebox {

namespace fs = std::filesystem;
using SteadyClock = std::chrono::steady_clock;

namespace {

int parseDecimal(const std::string& s) {
    int v = 0;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
    return r.ec == std::errc() ? v : 0;
}

std::string hex4(std::uint16_t v) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "%04x", v);
    return buf;
}

std::string busPath(int bus, int address) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "/dev/bus/usb/%03d/%03d", bus, address);
    return buf;
}

std::string libusbText(int code) {
    return std::string(libusb_error_name(code)) + ": " + libusb_strerror(code);
}

// One libusb context for the length of a call.
class Context {
  public:
    explicit Context(std::string& error) {
        if (const int r = libusb_init(&ctx_); r != 0) {
            ctx_ = nullptr;
            error = "libusb cannot start (" + libusbText(r) + "; is /dev/bus/usb there?)";
        }
    }
    ~Context() {
        if (ctx_ != nullptr) libusb_exit(ctx_);
    }
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;
    [[nodiscard]] libusb_context* get() const { return ctx_; }

  private:
    libusb_context* ctx_ = nullptr;
};

// A UVC device has a video-class (14) interface of subclass control (1) or streaming (2) in
// its configuration. The descriptors are the kernel's cached copies: no I/O to the device.
bool isUvc(libusb_device* dev) {
    libusb_config_descriptor* cfg = nullptr;
    if (libusb_get_active_config_descriptor(dev, &cfg) != 0 &&
        libusb_get_config_descriptor(dev, 0, &cfg) != 0) {
        return false;
    }
    bool uvc = false;
    for (int i = 0; i < cfg->bNumInterfaces && !uvc; ++i) {
        const libusb_interface& itf = cfg->interface[i];
        for (int a = 0; a < itf.num_altsetting && !uvc; ++a) {
            const libusb_interface_descriptor& alt = itf.altsetting[a];
            uvc = alt.bInterfaceClass == LIBUSB_CLASS_VIDEO &&
                  (alt.bInterfaceSubClass == 1 || alt.bInterfaceSubClass == 2);
        }
    }
    libusb_free_config_descriptor(cfg);
    return uvc;
}

// "1-1.2", the name sysfs gives the device under /sys/bus/usb/devices.
std::string portPath(libusb_device* dev) {
    std::uint8_t ports[8];
    const int n = libusb_get_port_numbers(dev, ports, sizeof ports);
    std::string s = std::to_string(libusb_get_bus_number(dev));
    for (int i = 0; i < n; ++i) s += (i == 0 ? "-" : ".") + std::to_string(ports[i]);
    return s;
}

std::string speedMbit(int speed) {
    switch (speed) {
        case LIBUSB_SPEED_LOW:
            return "1.5";
        case LIBUSB_SPEED_FULL:
            return "12";
        case LIBUSB_SPEED_HIGH:
            return "480";
        case LIBUSB_SPEED_SUPER:
            return "5000";
        case LIBUSB_SPEED_SUPER_PLUS:
            return "10000";
        default:
            return "";
    }
}

std::string stringDescriptor(libusb_device_handle* h, std::uint8_t index) {
    if (index == 0) return "";
    unsigned char buf[256];
    const int n = libusb_get_string_descriptor_ascii(h, index, buf, sizeof buf);
    return n > 0 ? std::string(reinterpret_cast<const char*>(buf), static_cast<std::size_t>(n))
                 : "";
}

UsbDeviceInfo infoFromLibusb(libusb_device* dev, const libusb_device_descriptor& d) {
    UsbDeviceInfo info;
    info.vendor_id = d.idVendor;
    info.product_id = d.idProduct;
    info.bus = libusb_get_bus_number(dev);
    info.address = libusb_get_device_address(dev);
    info.port_path = portPath(dev);
    info.speed = usbSpeedText(speedMbit(libusb_get_device_speed(dev)));
    // The kernel read the strings at enumeration; asking the device again costs control
    // transfers and needs write access to its usbfs node.
    const fs::path sysfs = fs::path("/sys/bus/usb/devices") / info.port_path;
    std::error_code ec;
    if (fs::is_directory(sysfs, ec)) {
        info.manufacturer = v4l2::readSmallFile(sysfs / "manufacturer");
        info.product = v4l2::readSmallFile(sysfs / "product");
        info.serial = v4l2::readSmallFile(sysfs / "serial");
        return info;
    }
    libusb_device_handle* h = nullptr;
    if (libusb_open(dev, &h) == 0) {
        info.manufacturer = stringDescriptor(h, d.iManufacturer);
        info.product = stringDescriptor(h, d.iProduct);
        info.serial = stringDescriptor(h, d.iSerialNumber);
        libusb_close(h);
    }
    return info;
}

}  // namespace

std::string usbSpeedText(const std::string& mbit) {
    if (mbit.empty()) return "";
    const char* name = mbit == "1.5"     ? "low"
                       : mbit == "12"    ? "full"
                       : mbit == "480"   ? "high"
                       : mbit == "5000"  ? "super"
                       : mbit == "10000" ? "super+"
                       : mbit == "20000" ? "super+ 2x2"
                                         : nullptr;
    return mbit + " Mbit/s" + (name != nullptr ? std::string(" (") + name + ")" : "");
}

std::optional<UsbDeviceInfo> usbInfoForVideoNode(const std::string& dev_path,
                                                 const std::string& sysfs_root) {
    std::error_code ec;
    std::string name = fs::path(dev_path).filename().string();
    if (name.rfind("video", 0) != 0) {  // a /dev/v4l/by-id/... link
        const fs::path real = fs::canonical(dev_path, ec);
        if (!ec) name = real.filename().string();
    }
    const fs::path root = fs::canonical(sysfs_root, ec);
    if (ec) return std::nullopt;
    const fs::path device = fs::canonical(root / "class" / "video4linux" / name / "device", ec);
    if (ec) return std::nullopt;
    const std::optional<fs::path> dir = v4l2::usbDeviceDirAbove(device, root);
    if (!dir) return std::nullopt;
    UsbDeviceInfo info;
    if (!v4l2::parseHex16(v4l2::readSmallFile(*dir / "idVendor"), info.vendor_id) ||
        !v4l2::parseHex16(v4l2::readSmallFile(*dir / "idProduct"), info.product_id)) {
        return std::nullopt;
    }
    info.manufacturer = v4l2::readSmallFile(*dir / "manufacturer");
    info.product = v4l2::readSmallFile(*dir / "product");
    info.serial = v4l2::readSmallFile(*dir / "serial");
    info.speed = usbSpeedText(v4l2::readSmallFile(*dir / "speed"));
    info.bus = parseDecimal(v4l2::readSmallFile(*dir / "busnum"));
    info.address = parseDecimal(v4l2::readSmallFile(*dir / "devnum"));
    info.port_path = dir->filename().string();
    return info;
}

std::vector<UsbDeviceInfo> listUsbVideoDevices(std::string& error) {
    std::vector<UsbDeviceInfo> out;
    Context ctx(error);
    if (ctx.get() == nullptr) return out;
    libusb_device** list = nullptr;
    const ssize_t n = libusb_get_device_list(ctx.get(), &list);
    if (n < 0) {
        error = "libusb cannot list USB devices (" + libusbText(static_cast<int>(n)) + ")";
        return out;
    }
    for (ssize_t i = 0; i < n; ++i) {
        libusb_device_descriptor d{};
        if (libusb_get_device_descriptor(list[i], &d) != 0 || !isUvc(list[i])) continue;
        out.push_back(infoFromLibusb(list[i], d));
    }
    libusb_free_device_list(list, 1);
    std::sort(out.begin(), out.end(), [](const UsbDeviceInfo& a, const UsbDeviceInfo& b) {
        return std::tie(a.bus, a.port_path) < std::tie(b.bus, b.port_path);
    });
    return out;
}

// ---- hotplug -------------------------------------------------------------------------------

struct UsbHotplug::Impl {
    libusb_context* ctx = nullptr;
    libusb_hotplug_callback_handle handle{};
    bool registered = false;
    std::optional<std::pair<std::uint16_t, std::uint16_t>> filter;
    std::function<void(const UsbEvent&)> on_event;
    // The rest belongs to the event thread (and to start() before the thread exists).
    bool enumerating = false;
    std::set<std::pair<int, int>> uvc_present;  // (bus, address) of UVC devices that arrived
    std::vector<std::pair<SteadyClock::time_point, UsbEvent>> repeats;  // delayed notices
    std::atomic<bool> stop{false};
    std::thread thread;

    ~Impl() {
        if (thread.joinable()) {
            stop.store(true);
            libusb_interrupt_event_handler(ctx);  // handle_events returns at once
            thread.join();
        }
        if (registered) libusb_hotplug_deregister_callback(ctx, handle);
        if (ctx != nullptr) libusb_exit(ctx);
    }

    void notify(const UsbEvent& e) {
        // This runs inside libusb's C callback: nothing may be thrown through it.
        try {
            if (on_event) on_event(e);
        } catch (...) {  // NOLINT(bugprone-empty-catch): a poke that failed is retried at 1 s
        }
    }

    bool matchesFilter(const UsbEvent& e) const {
        return filter && e.vendor_id == filter->first && e.product_id == filter->second;
    }

    void onHotplug(libusb_device* dev, libusb_hotplug_event event) {
        UsbEvent e;
        e.arrived = event == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED;
        libusb_device_descriptor d{};
        // The device descriptor is cached by libusb, so it is there even for a departure;
        // the configuration (the interfaces) is not.
        if (libusb_get_device_descriptor(dev, &d) == 0) {
            e.vendor_id = d.idVendor;
            e.product_id = d.idProduct;
        }
        e.bus = libusb_get_bus_number(dev);
        e.address = libusb_get_device_address(dev);
        const std::pair<int, int> key{e.bus, e.address};
        if (e.arrived) {
            if (!matchesFilter(e) && !isUvc(dev)) return;
            uvc_present.insert(key);
            if (enumerating) return;  // already there at start: nothing to retry for
            notify(e);
            // uvcvideo probes after the USB core announced the device, so /dev/videoN may
            // not exist yet: the manager's open right now can fail with NoDevice. Its 1 s
            // retry would cover that; a second poke ~300 ms later is quicker.
            UsbEvent again = e;
            again.repeat = true;
            repeats.emplace_back(SteadyClock::now() + std::chrono::milliseconds(300), again);
            return;
        }
        const bool known = uvc_present.erase(key) > 0;
        std::erase_if(repeats, [&](const auto& r) {
            return r.second.bus == e.bus && r.second.address == e.address;
        });
        if (known || matchesFilter(e)) notify(e);
    }

    void run() {
        while (!stop.load()) {
            auto wait = std::chrono::milliseconds(100);
            const auto now = SteadyClock::now();
            for (const auto& r : repeats) {
                const auto left =
                    std::chrono::duration_cast<std::chrono::milliseconds>(r.first - now);
                wait = std::clamp(left, std::chrono::milliseconds(1), wait);
            }
            timeval tv{0, static_cast<suseconds_t>(wait.count() * 1000)};
            const int r = libusb_handle_events_timeout_completed(ctx, &tv, nullptr);
            if (r != 0 && r != LIBUSB_ERROR_INTERRUPTED && r != LIBUSB_ERROR_TIMEOUT) {
                std::this_thread::sleep_for(std::chrono::milliseconds(50));  // do not spin
            }
            const auto after = SteadyClock::now();
            for (auto it = repeats.begin(); it != repeats.end();) {
                if (it->first > after) {
                    ++it;
                    continue;
                }
                const UsbEvent e = it->second;
                it = repeats.erase(it);
                notify(e);
            }
        }
    }
};

namespace {

int LIBUSB_CALL hotplugCallback(libusb_context* /*ctx*/, libusb_device* dev,
                                libusb_hotplug_event event, void* user) {
    static_cast<UsbHotplug::Impl*>(user)->onHotplug(dev, event);
    return 0;  // stay registered
}

}  // namespace

UsbHotplug::UsbHotplug(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

UsbHotplug::~UsbHotplug() = default;

std::unique_ptr<UsbHotplug> UsbHotplug::start(
    std::optional<std::pair<std::uint16_t, std::uint16_t>> filter,
    std::function<void(const UsbEvent&)> on_event, std::string& warning) {
    const std::string fallback = ": no USB hotplug, the camera is looked for every second";
    auto impl = std::make_unique<Impl>();
    impl->filter = filter;
    impl->on_event = std::move(on_event);
    if (const int r = libusb_init(&impl->ctx); r != 0) {
        impl->ctx = nullptr;
        warning = "libusb cannot start (" + libusbText(r) + "; is /dev/bus/usb there?)" + fallback;
        return nullptr;
    }
    if (libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG) == 0) {
        warning = "libusb has no hotplug support on this system" + fallback;
        return nullptr;
    }
    // Enumerate what is plugged in already, so that its departure is recognised later.
    impl->enumerating = true;
    const int r = libusb_hotplug_register_callback(
        impl->ctx, LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED | LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT,
        LIBUSB_HOTPLUG_ENUMERATE, filter ? filter->first : LIBUSB_HOTPLUG_MATCH_ANY,
        filter ? filter->second : LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY,
        hotplugCallback, impl.get(), &impl->handle);
    impl->enumerating = false;
    if (r != 0) {
        warning = "libusb hotplug registration failed (" + libusbText(r) + ")" + fallback;
        return nullptr;
    }
    impl->registered = true;
    Impl* raw = impl.get();
    impl->thread = std::thread([raw] { raw->run(); });
    return std::unique_ptr<UsbHotplug>(new UsbHotplug(std::move(impl)));
}

// ---- reset ---------------------------------------------------------------------------------

bool resetUsbDevice(const UsbDeviceInfo& dev, std::string& error) {
    const std::string where = "USB device " + busPath(dev.bus, dev.address);
    Context ctx(error);
    if (ctx.get() == nullptr) return false;
    libusb_device** list = nullptr;
    const ssize_t n = libusb_get_device_list(ctx.get(), &list);
    if (n < 0) {
        error = "libusb cannot list USB devices (" + libusbText(static_cast<int>(n)) + ")";
        return false;
    }
    libusb_device* found = nullptr;
    for (ssize_t i = 0; i < n && found == nullptr; ++i) {
        if (libusb_get_bus_number(list[i]) == dev.bus &&
            libusb_get_device_address(list[i]) == dev.address) {
            found = libusb_ref_device(list[i]);
        }
    }
    libusb_free_device_list(list, 1);
    if (found == nullptr) {
        error = "no USB device at bus " + std::to_string(dev.bus) + ", address " +
                std::to_string(dev.address) + ": unplugged, or re-enumerated under a new address";
        return false;
    }
    // Addresses are reused after 127 plugs: make sure it is still the same camera.
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(found, &d) == 0 &&
        (dev.vendor_id != 0 || dev.product_id != 0) &&
        (d.idVendor != dev.vendor_id || d.idProduct != dev.product_id)) {
        libusb_unref_device(found);
        error = where + " is now " + hex4(d.idVendor) + ":" + hex4(d.idProduct) + ", not " +
                hex4(dev.vendor_id) + ":" + hex4(dev.product_id) + "; not reset";
        return false;
    }
    libusb_device_handle* h = nullptr;
    int r = libusb_open(found, &h);
    libusb_unref_device(found);  // the handle holds its own reference
    if (r != 0) {
        if (r == LIBUSB_ERROR_ACCESS) {
            error = "cannot reset " + where +
                    ": no write access (facebox's user needs group "
                    "plugdev, given by the udev rule 60-facebox.rules)";
        } else if (r == LIBUSB_ERROR_NO_DEVICE) {
            error = "cannot reset " + where + ": it is gone";
        } else {
            error = "cannot open " + where + " (" + libusbText(r) + ")";
        }
        return false;
    }
    r = libusb_reset_device(h);
    libusb_close(h);
    // NOT_FOUND: the device came back with other descriptors and was re-enumerated; the reset
    // happened all the same, and the camera reappears as a new device.
    if (r == 0 || r == LIBUSB_ERROR_NOT_FOUND) return true;
    error = "USB reset of " + where + " failed (" + libusbText(r) + ")";
    return false;
}

UsbResetPolicy::UsbResetPolicy(int timeouts_before_reset, std::int64_t min_interval_ns)
    : threshold_(std::max(1, timeouts_before_reset)), min_interval_ns_(min_interval_ns) {}

bool UsbResetPolicy::onTimeout(std::int64_t now_ns) {
    ++consecutive_;
    if (consecutive_ < threshold_) return false;
    // Too soon after the last reset: keep counting, the next timeout past the interval resets.
    if (last_reset_ns_ && now_ns - *last_reset_ns_ < min_interval_ns_) return false;
    last_reset_ns_ = now_ns;
    consecutive_ = 0;
    return true;
}

}  // namespace facebox
