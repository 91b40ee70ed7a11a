// A take's reference video (issue 14, item 5): the camera picture scaled to a fixed width,
// each frame a JPEG (libjpeg-turbo), muxed by FFmpeg's libavformat into a QuickTime .mov with
// a timecode track (tmcd) that starts at the take's first timecode. Stage tools line it up
// with the take's CSV rows by that timecode. docs/STORAGE.md describes the file.
//
// Threads. offer() is called by the pipeline thread and never blocks or allocates: it copies
// the frame into a free one of a few slots preallocated at construction (a copy of a
// 1280x720 YUYV frame costs ~0.04 ms of CPU, scaling it there would cost ~0.24 ms and OpenCV's
// scratch allocations; bench/bench_video.cpp) and wakes the video thread ("fb-video") through
// an eventfd. When every slot is still waiting to be encoded the frame is dropped and counted:
// the video never slows the pipeline, and a drop leaves a gap in the timeline (pts come from
// the capture timestamps), never a speed-up. The video thread scales, encodes and muxes; it is
// the only one that touches the file. close() (any one other thread, the take thread in the
// daemon) drains the slots, finishes the file and joins the thread.
//
// File layout. By default a fragmented mov (empty moov, a fragment every 0.5 s, fdatasync
// after each): a crash or power cut leaves a file every player and ffprobe read up to the
// last fragment synced. The trailer adds only an index (mfra).
//
// Errors. Opening (the file, the muxer, the header) throws: facebox::IoError with the errno
// for the file system, facebox::Error for anything else. Once running, nothing throws: a
// failed write (disk full, read-only) puts the video in failed() with the reason; later
// frames are dropped, what was synced stays readable, and close() reports it in the stats.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "pipeline/timecode.hpp"
#include "pipeline/types.hpp"

namespace facebox {

struct ReferenceVideoOptions {
    std::string path;  // the .mov to create (truncated if it exists)
    // The frames offer() will get; others (another size or format) are dropped.
    PixelFormat format = PixelFormat::Yuyv;
    int width = 0;
    int height = 0;
    int out_width = 640;     // even; the height keeps the aspect, rounded to even
    double fps = 30.0;       // the camera's rate: the nominal frame duration (the last frame's)
    Timecode start;          // the timecode of the first frame offered (the take's first row)
    // The header (with the timecode track's start) written when the first frame arrives, from
    // the timecode offer() gives it (a take's first row), not at open; `start` gives the rate
    // only. A video that never gets a frame is written with `start`.
    bool start_from_first_frame = false;
    int quality = 80;        // JPEG quality, 1..100
    int slots = 3;           // frame copies waiting for the video thread, at least 1
    bool fragmented = true;  // false: one moov written by close() (a crash leaves no video)
    // Test seam: runs on the video thread before each frame is encoded (a slow encoder).
    std::function<void()> before_encode;
};

struct ReferenceVideoStats {
    std::uint64_t offered = 0;  // offer() calls while open
    std::uint64_t written = 0;  // frames in the file
    std::uint64_t dropped = 0;  // offered but not written: no free slot, wrong size, failed
    std::uint64_t bytes = 0;    // the file's size
    bool failed = false;
    std::string error;   // why it failed ("" if it did not)
    int error_code = 0;  // errno of a file-system failure, else 0 (see IoError)
};

class ReferenceVideo {
  public:
    // Creates the file and writes its header; starts the video thread.
    explicit ReferenceVideo(ReferenceVideoOptions options);
    // close()s.
    ~ReferenceVideo();
    ReferenceVideo(const ReferenceVideo&) = delete;
    ReferenceVideo& operator=(const ReferenceVideo&) = delete;

    // Pipeline thread: queues a copy of `frame` stamped `capture_timestamp_ns` (the kernel's
    // monotonic capture time). false if it was dropped (counted). Never blocks, never
    // allocates, never throws; after close() it ignores the frame (not counted).
    bool offer(const FrameView& frame, std::int64_t capture_timestamp_ns) noexcept;
    // The same, with the frame's timecode (start_from_first_frame takes the first one's).
    bool offer(const FrameView& frame, std::int64_t capture_timestamp_ns,
               const Timecode& timecode) noexcept;

    // Encodes what is queued, writes the trailer, closes the file, joins the thread.
    // Idempotent: later calls return the same stats. Never throws.
    ReferenceVideoStats close() noexcept;

    // Any thread: the counters so far.
    [[nodiscard]] ReferenceVideoStats stats() const;
    [[nodiscard]] bool failed() const;
    [[nodiscard]] int outWidth() const;
    [[nodiscard]] int outHeight() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facebox
