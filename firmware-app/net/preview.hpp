// The preview image behind /preview.mjpeg and /snapshot.jpg: the camera frame scaled down to
// the preview width with the tracking overlay drawn on it (search windows, markers, lost ones
// in red, state, fps, REC, calibration step), encoded as JPEG with libjpeg-turbo; and the
// "NO CAMERA" card served while the camera is absent.
//
// Pure: no I/O, no threads, no clocks. The HTTP server calls it on its preview thread, only
// while someone watches and at most http.preview_fps times a second (its decision, not ours).
// One renderer per thread: render() reuses its buffers and is not reentrant.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/types.hpp"

namespace facebox::net {

struct PreviewOverlay {
    std::string state;        // "tracking", "searching", "no camera", "calibrating"
    std::string calibration;  // "" or e.g. "step 3/15: jaw_open - make the pose, press POSE"
    double fps = 0.0;
    bool recording = false;
};

class PreviewRenderer {
  public:
    // out_width: preview width in pixels (http.preview_width); the height follows the frame's
    // aspect. jpeg_quality: 1..100.
    PreviewRenderer(const Layout& layout, int out_width, int jpeg_quality = 80);
    ~PreviewRenderer();
    PreviewRenderer(const PreviewRenderer&) = delete;
    PreviewRenderer& operator=(const PreviewRenderer&) = delete;
    PreviewRenderer(PreviewRenderer&&) noexcept;
    PreviewRenderer& operator=(PreviewRenderer&&) noexcept;

    // The frame (any PixelFormat) at out_width x round(height * out_width / width), with every
    // marker's search window and position (result.markers, layout order), the state, fps, REC
    // and calibration text, as a JPEG into `jpeg` (resized to the image's size). A frame with
    // no pixels (or missing planes) gives the NO CAMERA card; `jpeg` is empty if encoding fails.
    void render(const FrameView& frame, const FrameResult& result, const PreviewOverlay& overlay,
                std::vector<std::uint8_t>& jpeg);

    // A dark "NO CAMERA" card with the state (and calibration step, if any) at
    // out_width x (out_width * 9 / 16).
    void renderNoCamera(const PreviewOverlay& overlay, std::vector<std::uint8_t>& jpeg);

    [[nodiscard]] int outWidth() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facebox::net
