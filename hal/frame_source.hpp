// Frame sources for offline use and for the demo camera: raw YUYV files, video files and
// image sequences (OpenCV), and the synthetic `demo:` camera. A source hands out one frame at
// a time as a FrameView into memory it owns, valid until the next read().
//
// Source strings (SPEC section 2):
//   demo:                      synthetic helmet camera (hal/synth), looping
//   yuyv:PATH@WIDTHxHEIGHT     raw YUYV frames back to back (v4l2-ctl --stream-to)
//   anything else              a video file or an image-sequence pattern, through OpenCV
// Live cameras (v4l2:, libcamera:) arrive with the daemon issue behind the same interface.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hal/camera_source.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox {

struct SourceInfo {
    std::string description;  // for logs and status ("yuyv file take.yuyv, 1280x720")
    int width = 0;
    int height = 0;
    double fps = 0.0;          // nominal rate; 0 if unknown
    std::int64_t frames = -1;  // total frames if known, else -1
};

enum class ReadStatus {
    Ok,         // `frame` is valid
    End,        // no more frames
    Truncated,  // the file ended inside a frame: reported, never used as a frame
    BadFrame,   // a frame could not be decoded (skipped); more may follow
};

class FrameSource {
public:
    virtual ~FrameSource() = default;
    [[nodiscard]] virtual const SourceInfo& info() const = 0;
    // Reads the next frame. The view stays valid until the next call or destruction.
    virtual ReadStatus read(FrameView& frame) = 0;
};

struct SourceOptions {
    // Needed by demo: (it renders this layout) and as the expected size for others.
    const Layout* layout = nullptr;
    int width = 1280;
    int height = 720;
    double fps = 30.0;
    // demo: pace frames at fps in real time (the daemon) or as fast as possible (tests).
    bool realtime = false;
    // demo: loop forever (the daemon) or stop after one session (offline).
    bool loop = true;
    std::uint64_t seed = 1;
};

// Opens a source by its string. Throws facebox::Error with a one-line reason (missing file,
// bad size, unreadable video).
std::unique_ptr<FrameSource> openSource(const std::string& spec, const SourceOptions& options);
std::unique_ptr<FrameSource> openSource(const CameraSource& source, const SourceOptions& options);

// Raw YUYV file reader (exposed for tests).
std::unique_ptr<FrameSource> openYuyvFile(const std::string& path, int width, int height,
                                          double fps);

// "a FIFO", "a directory", "a socket", ...: what a path is, for errors refusing it as input.
const char* describeFileType(unsigned mode);
// Throws facebox::Error unless `path` is a regular file or a character device (stat, without
// opening: a FIFO would block). `label` starts the message.
void checkInputFileType(const std::string& path, const std::string& label);

// Converts an 8-bit BGR image (OpenCV's order) to YUYV, BT.601 limited range, chroma co-sited
// with the even pixel ([1 2 1] / 4 filter). dst holds width*height*2 bytes; width even.
void bgrToYuyv(const std::uint8_t* bgr, int bgr_stride, int width, int height,
               std::uint8_t* dst);

}  // namespace facebox
