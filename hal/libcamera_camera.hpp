// The libcamera camera backend (libcamera 0.0.x, Debian 12): CSI sensors behind an ISP (the
// Raspberry Pi, Rockchip), UVC webcams through libcamera's uvcvideo pipeline, and vimc in the
// VM tests. Sources: `libcamera:N` (the Nth camera in CameraManager::cameras() order) or
// `libcamera:<camera id>` (as `facebox devices` or `cam -l` prints it).
//
// open():  start the process's one CameraManager (shared, reference counted: libcamera forbids
//          two; it stops when the last user closes) -> find the camera -> acquire() ->
//          generateConfiguration(VideoRecording, else Viewfinder) -> the first of YUYV, NV12,
//          YUV420, YUV422 that validate() accepts at exactly [camera] width x height (RGB888 /
//          BGR888 as a last resort, converted to YUYV on read: libcamera's vimc offers only
//          those; a copy per frame, fine for tests, slow at 1080p) ->
//          configure() -> FrameBufferAllocator -> mmap every plane (dmabuf fds; planes may share
//          one fd at different offsets) -> one Request per buffer -> [camera.controls] by
//          libcamera control name (case-insensitive), checked against camera->controls().
// start(): camera->start() with the controls and FrameDurationLimits {d, d} for camera.fps
//          (where the camera has that control), then every free request is queued with them.
// read():  completions arrive on libcamera's thread and are bridged into an eventfd (fd());
//          read() takes the newest completed request (older ones are requeued and counted as
//          dropped: latest wins) and hands it out zero-copy; the FrameRef requeues it when it
//          dies, from any thread, never after stop(). Cancelled requests and FrameError buffers
//          are BadFrame; a removed camera (cameraRemoved) is Lost with NoDevice.
//
// Timestamps are the buffer's FrameMetadata::timestamp, CLOCK_MONOTONIC like V4L2's. The
// pure decisions (source strings, format choice, plane layout, control names and values) are
// free functions in facebox::libcam, testable without libcamera or a camera.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "hal/camera.hpp"
#include "hal/fd.hpp"
#include "hal/libcamera_logic.hpp"

namespace libcamera {
class Camera;
class CameraConfiguration;
class ControlList;
class FrameBufferAllocator;
}  // namespace libcamera

namespace facebox {


struct LibcameraSettings {
    std::string source = "libcamera:0";
    int width = 1280;
    int height = 720;
    double fps = 30.0;
    std::vector<std::pair<std::string, std::int64_t>> controls;  // by libcamera control name
    int controls_line = 0;
    int buffers = 4;  // at least; the pipeline handler may want more
};

LibcameraSettings libcameraSettings(const CameraConfig& config);

class LibcameraManagerRef;
class LibcameraStream;

class LibcameraCamera final : public Camera {
  public:
    explicit LibcameraCamera(LibcameraSettings settings);
    ~LibcameraCamera() override;
    LibcameraCamera(const LibcameraCamera&) = delete;
    LibcameraCamera& operator=(const LibcameraCamera&) = delete;

    CameraResult open() override;
    CameraResult start() override;
    void stop() override;
    void close() override;
    [[nodiscard]] int fd() const override;
    ReadResult read(FrameRef& out) override;

  private:
    CameraResult openSteps();
    CameraResult configureStream();
    CameraResult allocateBuffers();
    CameraResult prepareControls();
    void stopStream();
    ReadResult lose(CameraErrorKind kind, std::string message);
    ReadResult deliverConverted(std::uint32_t index, const FrameView& rgb, FrameRef& out);
    void noteRate(std::optional<std::int64_t> frame_duration_us, const FrameView& frame);

    LibcameraSettings settings_;
    // settings_.source read once, at construction (nullopt: source_error_ says why; open()
    // reports it as NoDevice).
    std::optional<libcam::LibcameraSource> source_;
    std::string source_error_;
    std::unique_ptr<LibcameraManagerRef> manager_;
    std::shared_ptr<libcamera::Camera> camera_;
    bool acquired_ = false;
    bool started_ = false;
    std::unique_ptr<libcamera::CameraConfiguration> config_;
    std::unique_ptr<libcamera::FrameBufferAllocator> allocator_;
    std::unique_ptr<libcamera::ControlList> controls_;  // start() and the first requests
    std::shared_ptr<LibcameraStream> stream_;           // held by FrameRefs too
    std::vector<std::uint32_t> taken_;                  // read()'s scratch, no per-frame alloc
    std::optional<EventFd> events_;  // completions and removal, bridged from libcamera's thread
    std::optional<std::uint32_t> last_sequence_;
    bool limits_rate_ = false;  // info_.fps is what FrameDurationLimits asked for
    std::optional<std::pair<std::int64_t, std::uint64_t>> rate_start_;  // first frame: ts, seq
    bool swap_rb_ = false;                                              // BGR888: R,G,B in memory
    std::shared_ptr<FrameSlots> converted_;  // RGB formats only: YUYV copies
    std::vector<std::uint8_t> row_;          // BGR888 -> B,G,R, one row
};

// For `facebox devices`: what libcamera sees.
struct LibcameraCameraInfo {
    std::string id;
    std::string model;
    std::vector<std::string> formats;  // "YUYV 1280x720", one per format and size
};
// Every camera libcamera lists, in its order. Empty with `error` set when the CameraManager
// cannot start; empty without error when there is simply no camera.
std::vector<LibcameraCameraInfo> listLibcameraCameras(std::string& error);

}  // namespace facebox
