// `facebox devices [--json]`: what cameras and GPIO chips this machine has, and the
// camera.source line for each camera (SPEC section 2): V4L2 nodes and GPIO chips from
// hal/device_list, libcamera cameras and USB video devices from their backends. Finding nothing is
// not an error: each empty section says so and the exit code is 0, so it is safe in scripts and on
// a bare board.
#include <cstddef>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "firmware-app/cli/commands.hpp"
#include "hal/device_list.hpp"
#include "hal/libcamera_camera.hpp"
#include "hal/usb_camera.hpp"

namespace facebox {
namespace {

using nlohmann::json;

struct DevicesArgs {
    bool json = false;
};

json sizeJson(const V4l2FrameSize& s) {
    json j;
    const v4l2::FrameSizeRange& r = s.size;
    if (r.discrete()) {
        j = {{"width", r.min_width}, {"height", r.min_height}};
    } else {
        j = {{"min_width", r.min_width},   {"max_width", r.max_width},
             {"step_width", r.step_width}, {"min_height", r.min_height},
             {"max_height", r.max_height}, {"step_height", r.step_height},
             {"continuous", s.continuous}};
    }
    if (s.fpsRange()) {
        j["min_fps"] = s.min_fps;
        j["max_fps"] = s.max_fps;
    } else {
        j["fps"] = s.fps;
    }
    return j;
}

std::string usbId(const UsbDeviceInfo& u) {
    return v4l2::toString({u.vendor_id, u.product_id});
}

json usbJson(const UsbDeviceInfo& u) {
    char vid[8], pid[8];
    std::snprintf(vid, sizeof vid, "%04x", u.vendor_id);
    std::snprintf(pid, sizeof pid, "%04x", u.product_id);
    return {{"id", usbId(u)},       {"vendor_id", vid},
            {"product_id", pid},    {"manufacturer", u.manufacturer},
            {"product", u.product}, {"serial", u.serial},
            {"speed", u.speed},     {"bus", u.bus},
            {"address", u.address}, {"port_path", u.port_path}};
}

// "046d:0825  Logitech "HD Webcam C270"  480 Mbit/s (high)  bus 1 port 1-1  serial 1234"
std::string describeUsb(const UsbDeviceInfo& u) {
    std::string text = usbId(u);
    if (!u.manufacturer.empty()) text += "  " + u.manufacturer;
    if (!u.product.empty()) text += (u.manufacturer.empty() ? "  \"" : " \"") + u.product + "\"";
    if (!u.speed.empty()) text += "  " + u.speed;
    text += "  bus " + std::to_string(u.bus) + " port " + u.port_path;
    if (!u.serial.empty()) text += "  serial " + u.serial;
    return text + "\n  source = \"v4l2:usb:" + usbId(u) + "\"\n";
}

// libcamera:N is the camera's index in libcamera's order (SPEC section 2).
std::string libcameraSource(std::size_t index) {
    return "libcamera:" + std::to_string(index);
}

json libcameraJson(const LibcameraCameraInfo& c, std::size_t index) {
    return {{"index", index},
            {"id", c.id},
            {"model", c.model},
            {"formats", c.formats},
            {"source", libcameraSource(index)}};
}

std::string describeLibcamera(const LibcameraCameraInfo& c, std::size_t index) {
    std::string text = std::to_string(index) + "  " + c.id + "  \"" + c.model + "\"\n";
    for (const std::string& f : c.formats) text += "  " + f + "\n";
    return text + "  source = \"" + libcameraSource(index) + "\"\n";
}

json v4l2Json(const V4l2NodeInfo& n) {
    if (!n.error.empty()) return {{"path", n.path}, {"error", n.error}};
    json formats = json::array();
    for (const V4l2FormatInfo& f : n.formats) {
        json sizes = json::array();
        for (const V4l2FrameSize& s : f.sizes) sizes.push_back(sizeJson(s));
        formats.push_back({{"fourcc", f.name}, {"description", f.description}, {"sizes", sizes}});
    }
    json j = {{"path", n.path},         {"driver", n.driver}, {"card", n.card},
              {"bus_info", n.bus_info}, {"kind", n.kind},     {"capture", n.capture},
              {"formats", formats},     {"usb", nullptr}};
    if (n.usb) j["usb"] = usbJson(*n.usb);
    if (n.capture) j["source"] = n.source;
    return j;
}

json gpioJson(const GpioChipInfo& c) {
    if (!c.error.empty()) return {{"path", c.path}, {"name", c.name}, {"error", c.error}};
    json lines = json::array();
    for (const GpioLineInfo& l : c.lines) {
        lines.push_back({{"offset", l.offset},
                         {"name", l.name},
                         {"direction", l.output ? "output" : "input"},
                         {"active_low", l.active_low},
                         {"used", l.used},
                         {"consumer", l.consumer}});
    }
    return {{"path", c.path},
            {"name", c.name},
            {"label", c.label},
            {"line_count", c.line_count},
            {"lines", lines}};
}

// One section of the text output: a heading and its entries, or one "none found" line.
void printSection(const char* heading, const char* none, const std::vector<std::string>& entries,
                  const std::string& error) {
    if (!error.empty()) std::printf("%s: %s\n", heading, error.c_str());
    if (entries.empty()) {
        if (error.empty()) std::printf("%s\n", none);
        return;
    }
    std::printf("%s:\n", heading);
    for (const std::string& e : entries) std::fputs(e.c_str(), stdout);
}

int runDevices(const DevicesArgs& a) {
    const std::shared_ptr<V4l2Sys> sys = kernelV4l2Sys();
    const std::vector<V4l2NodeInfo> nodes = listV4l2Nodes(*sys);
    std::string gpio_error;
    const std::vector<GpioChipInfo> chips = listGpioChips(gpio_error);

    std::string libcamera_error, usb_error;
    const std::vector<LibcameraCameraInfo> cameras = listLibcameraCameras(libcamera_error);
    const std::vector<UsbDeviceInfo> usb_devices = listUsbVideoDevices(usb_error);

    if (a.json) {
        json v4l2 = json::array();
        for (const V4l2NodeInfo& n : nodes) v4l2.push_back(v4l2Json(n));
        json libcamera = json::array();
        for (std::size_t i = 0; i < cameras.size(); ++i) {
            libcamera.push_back(libcameraJson(cameras[i], i));
        }
        json usb = json::array();
        for (const UsbDeviceInfo& u : usb_devices) {
            usb.push_back(usbJson(u));
            usb.back()["source"] = "v4l2:usb:" + usbId(u);
        }
        json gpio = json::array();
        for (const GpioChipInfo& c : chips) gpio.push_back(gpioJson(c));
        json errors = json::object();
        if (!gpio_error.empty()) errors["gpio"] = gpio_error;
        if (!libcamera_error.empty()) errors["libcamera"] = libcamera_error;
        if (!usb_error.empty()) errors["usb"] = usb_error;
        const json out = {{"v4l2", v4l2},
                          {"libcamera", libcamera},
                          {"usb", usb},
                          {"gpio", gpio},
                          {"errors", errors}};
        std::printf("%s\n", out.dump(2).c_str());
        return kExitOk;
    }

    std::vector<std::string> v4l2_text, libcamera_text, usb_text, gpio_text;
    for (const V4l2NodeInfo& n : nodes) v4l2_text.push_back(describeV4l2Node(n));
    for (std::size_t i = 0; i < cameras.size(); ++i) {
        libcamera_text.push_back(describeLibcamera(cameras[i], i));
    }
    for (const UsbDeviceInfo& u : usb_devices) usb_text.push_back(describeUsb(u));
    for (const GpioChipInfo& c : chips) gpio_text.push_back(describeGpioChip(c));
    printSection("V4L2 devices (/dev/video*)", "no V4L2 devices (/dev/video*)", v4l2_text, "");
    std::printf("\n");
    printSection("libcamera cameras", "no libcamera cameras", libcamera_text, libcamera_error);
    std::printf("\n");
    printSection("USB video devices", "no USB video devices", usb_text, usb_error);
    std::printf("\n");
    printSection("GPIO chips (/dev/gpiochip*)", "no GPIO chips (/dev/gpiochip*)", gpio_text,
                 gpio_error);
    return kExitOk;
}

}  // namespace

void addDevicesCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<DevicesArgs>();
    CLI::App* cmd = app.add_subcommand(
        "devices",
        "List cameras and GPIO chips: V4L2 nodes with their formats, frame sizes and frame "
        "rates and the camera.source line that selects each, libcamera cameras, USB video "
        "devices, GPIO chips with their lines. Finding none is not an error (exit 0).");
    cmd->add_flag("--json", args->json,
                  "print one JSON object with arrays v4l2, libcamera, usb and gpio");
    cmd->callback([args, &exit_code] { exit_code = runDevices(*args); });
}

}  // namespace facebox
