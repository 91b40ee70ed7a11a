// The one camera interface the daemon's poll loop drives, whatever is behind it: a V4L2 device
// (hal/v4l2_camera), the demo or a replayed file made to look like a device
// (hal/source_camera), or in tests a TestCamera (tests/support/test_camera). The shape follows
// camera-streamer's narrow device interface and libcamera's explicit state machine:
//
//   Absent --open()--> Opening --start()--> Streaming --stop()--> Opening --close()--> Absent
//                                             |
//                                   read() == Lost (unplug, I/O error)
//                                             v
//                                           Lost --close()--> Absent
//
// open() or start() in the wrong state is an error (CameraErrorKind::Io naming the call and
// the state); stop(), close() and read() are harmless in any state (read() answers WouldBlock
// unless streaming, Lost once lost). Failures are typed (CameraError), not logged and
// dropped: the camera layer never logs, the daemon decides what to show.
//
// Threads: a Camera is driven from one thread. FrameRefs it hands out may be moved to, and
// destroyed on, any other thread; they keep the buffer memory alive even past close() or the
// camera's destruction (the buffer pool is reference counted), so a pipeline still reading
// a frame while the camera thread reconnects never reads unmapped memory. Two rules for
// holders: keep at most two FrameRefs at a time (the V4L2 backend has 4 buffers, and a buffer
// on loan is one the driver cannot fill), and drop them soon after a loss: a V4L2 fd stays
// open while a frame of it is held, and an unplugged node whose fd is still open keeps its
// /dev/videoN number, so the device would come back under another one. Copy a frame that
// must be kept (the preview's last image) instead of holding its FrameRef.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hal/camera_config.hpp"
#include "hal/usb_camera.hpp"       // UsbDeviceInfo (no libusb types)
#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox {

enum class CameraState { Absent, Opening, Streaming, Lost };

enum class CameraErrorKind {
    NoDevice,    // not there (no node, no matching USB id, unplugged, not a capture device)
    Busy,        // another process streams from it
    BadFormat,   // the configured size / pixel format / frame layout is not offered
    BadControl,  // [camera.controls]: unknown name, bad value, read-only or refused
    Timeout,     // streaming, but no frame arrived in time (set by the CameraManager)
    BadFrame,    // a frame was corrupt (counted and skipped, never fatal)
    Io,          // any other failure, including a call in the wrong state
};

struct CameraError {
    CameraErrorKind kind = CameraErrorKind::Io;
    std::string message;
};

const char* toString(CameraState state);
const char* toString(CameraErrorKind kind);
// "no device: /dev/video0: No such file or directory"
std::string describe(const CameraError& error);

// The result of open() and start(): ok, or why not.
struct [[nodiscard]] CameraResult {
    std::optional<CameraError> error;
    [[nodiscard]] bool ok() const { return !error.has_value(); }
    explicit operator bool() const { return ok(); }
    static CameraResult success() { return {}; }
    static CameraResult failure(CameraErrorKind kind, std::string message) {
        return {CameraError{kind, std::move(message)}};
    }
};

// One control as `v4l2-ctl --list-ctrls` shows it.
struct CameraControl {
    std::string name;   // v4l2-ctl's name: "white_balance_automatic"
    std::string label;  // the driver's: "White Balance, Automatic"
    std::string type;   // "int", "bool", "menu", "intmenu", "int64", "button", ...
    std::int64_t minimum = 0;
    std::int64_t maximum = 0;
    std::int64_t step = 1;
    std::int64_t default_value = 0;
    std::optional<std::int64_t> value;  // current value, when readable
    bool read_only = false;
    bool inactive = false;          // e.g. exposure while auto exposure is on
    std::vector<std::string> menu;  // "1: 50 Hz" per valid entry
};

struct CameraInfo {
    std::string backend;      // "v4l2", "demo", "replay", "test"
    std::string description;  // one line for logs and status
    std::string driver;       // VIDIOC_QUERYCAP driver ("uvcvideo", "vivid"); "" if none
    std::string card;
    std::string bus_info;
    std::string device;  // "/dev/video0" (resolved from usb:VID:PID), or the source
    int width = 0;
    int height = 0;
    double fps = 0.0;                     // the rate the driver (or the pacing timer) chose
    double requested_fps = 0.0;           // the configured rate, for "asked 60, got 30"
    std::string pixel_format;             // what the device sends: "YUYV" or "MJPG"
    std::string timestamps;               // "monotonic" (kernel) or "dequeue" (stamped on arrival)
    std::vector<CameraControl> controls;  // all the device has
    std::vector<std::pair<std::string, std::int64_t>> applied;  // config controls, read back
    std::optional<UsbDeviceInfo> usb;  // the USB device behind a V4L2 node (sysfs), if any
};

// Counters over the camera object's whole life (they survive close() and reopen).
struct CameraCounters {
    std::uint64_t frames = 0;      // frames handed out
    std::uint64_t bad_frames = 0;  // corrupt frames skipped (V4L2 error flag, bad JPEG, short)
    std::uint64_t dropped = 0;     // frames lost before us: sequence gaps, no free buffer
};

// Who gets a frame's buffer back. release() may run on any thread.
class FrameReleaser {
  public:
    virtual ~FrameReleaser() = default;
    virtual void releaseFrame(std::uint32_t slot) noexcept = 0;
};

// A frame on loan from a camera: a FrameView plus the duty to give the buffer back (for
// V4L2, VIDIOC_QBUF) when destroyed or reset. Move-only; no allocation per frame.
class FrameRef {
  public:
    FrameRef() = default;
    FrameRef(const FrameView& view, std::shared_ptr<FrameReleaser> owner, std::uint32_t slot)
        : view_(view), owner_(std::move(owner)), slot_(slot) {}
    ~FrameRef() { reset(); }
    FrameRef(const FrameRef&) = delete;
    FrameRef& operator=(const FrameRef&) = delete;
    FrameRef(FrameRef&& other) noexcept
        : view_(other.view_), owner_(std::move(other.owner_)), slot_(other.slot_) {}
    FrameRef& operator=(FrameRef&& other) noexcept;

    void reset() noexcept;
    [[nodiscard]] bool valid() const { return owner_ != nullptr; }
    explicit operator bool() const { return valid(); }
    [[nodiscard]] const FrameView& view() const { return view_; }

  private:
    FrameView view_;
    std::shared_ptr<FrameReleaser> owner_;
    std::uint32_t slot_ = 0;
};

enum class ReadResult {
    Ok,          // `out` holds a frame
    WouldBlock,  // nothing ready: poll fd() again
    BadFrame,    // a corrupt frame was skipped (counted); more may be ready
    Lost,        // the device is gone or failed (lastError() says why): close() and retry
};

class Camera {
  public:
    virtual ~Camera() = default;

    // Absent -> Opening: finds and opens the device, negotiates size, format, rate and
    // controls. On failure the camera stays Absent (nothing is left open).
    virtual CameraResult open() = 0;
    // Opening -> Streaming.
    virtual CameraResult start() = 0;
    // Streaming -> Opening. Harmless in other states.
    virtual void stop() = 0;
    // Any state -> Absent, releasing every kernel resource. Never blocks on a dead device.
    virtual void close() = 0;
    // Pollable (POLLIN) for frame readiness while Streaming; -1 in every other state, so a
    // closed or lost device can never make the loop spin. POLLERR/POLLHUP mean: call read().
    [[nodiscard]] virtual int fd() const = 0;
    // Non-blocking. Streaming -> Lost when it returns Lost.
    virtual ReadResult read(FrameRef& out) = 0;

    [[nodiscard]] CameraState state() const { return state_; }
    [[nodiscard]] const CameraInfo& info() const { return info_; }
    [[nodiscard]] const CameraCounters& counters() const { return counters_; }
    // Why the last open()/start() failed, why the camera was lost, or the last bad frame.
    [[nodiscard]] const std::optional<CameraError>& lastError() const { return error_; }

  protected:
    CameraResult fail(CameraErrorKind kind, std::string message);
    CameraResult wrongState(const char* call);

    CameraState state_ = CameraState::Absent;
    CameraInfo info_;
    CameraCounters counters_;
    std::optional<CameraError> error_;
};

// A small pool of owned frame buffers handed out as FrameRefs: used by the backends that
// produce frames in user memory (decoded MJPEG, replayed files, the test camera). Slots are
// allocated once per frame size; a slot is free again when its FrameRef dies.
class FrameSlots final : public FrameReleaser, public std::enable_shared_from_this<FrameSlots> {
  public:
    explicit FrameSlots(int count);
    // A free slot, or -1 if every slot is on loan (the caller drops the frame).
    int acquire();
    // Gives a slot acquired but not turned into a FrameRef back.
    void releaseFrame(std::uint32_t slot) noexcept override;
    std::vector<std::uint8_t>& storage(int slot) { return storage_[slot]; }
    FrameRef makeRef(int slot, const FrameView& view);
    [[nodiscard]] int count() const { return static_cast<int>(storage_.size()); }

  private:
    std::vector<std::vector<std::uint8_t>> storage_;
    std::unique_ptr<std::atomic<bool>[]> in_use_;
};

// Copies a frame (any PixelFormat) tightly packed into `dst` (resized only when too small)
// and returns a view of the copy, with the source's timestamp and sequence.
FrameView copyFrame(const FrameView& src, std::vector<std::uint8_t>& dst);
// Bytes a tightly packed frame of this format and size takes.
std::size_t frameBytes(PixelFormat format, int width, int height);

// Extra knobs for makeCamera that the config does not carry.
struct CameraOptions {
    std::uint64_t demo_seed = 1;
    std::string sysfs_root = "/sys";  // v4l2:usb:VID:PID resolution (tests fake it)
    std::string dev_root = "/dev";
};

// Makes the camera for `config.source` (SPEC section 2): v4l2:/dev/videoN, v4l2:usb:VID:PID,
// demo:, yuyv:PATH@WxH, or a video file / image sequence (both looped, paced at fps).
// `layout` is needed by demo:. Throws facebox::Error for a malformed source string (a
// start-up config error); a missing device or file is not an error here but open()'s NoDevice.
std::unique_ptr<Camera> makeCamera(const CameraConfig& config, const Layout* layout,
                                   const CameraOptions& options = {});

}  // namespace facebox
