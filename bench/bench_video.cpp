// Micro-benchmarks of a take's reference video (firmware-app/storage/reference_video) per
// frame, on the built-in synth's 1280x720 YUYV picture scaled to 640 wide:
//
//  - Video/copy/1280x720: what offer() does on the pipeline thread (copyFrame into a slot).
//  - Video/scale/1280x720_640: hal/frame_jpeg's FrameScaler, YUYV -> NV12 640x360 (the
//    alternative to copying on the pipeline thread).
//  - Video/encode/640x360: JpegEncoder::encodeNv12 at quality 80 (range expansion + TurboJPEG).
//  - Video/scale_encode/1280x720_640: the two together, the video thread's work per frame
//    before muxing; .../via_bgr: the preview's route (NV12 -> BGR, tjCompress2) for comparison.
//  - Video/file/1280x720_640: ReferenceVideo end to end (offer, scale, encode, mux into a .mov
//    in /tmp), every frame waited for; wall time per frame.
//
// Own binary, apart from facebox_microbench: this one loads OpenCV, which that one must not
// (valgrind, see bench/CMakeLists.txt). Figures: docs/PERFORMANCE.md.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware-app/config/default_config.hpp"
#include "firmware-app/storage/reference_video.hpp"
#include "hal/camera.hpp"
#include "hal/frame_jpeg.hpp"
#include "hal/synth/session.hpp"

namespace facebox::bench {
namespace {

constexpr int kW = 1280;
constexpr int kH = 720;
constexpr int kOutW = 640;
constexpr int kOutH = 360;
constexpr int kQuality = 80;

struct VideoScene {
    std::vector<std::uint8_t> yuyv;
    FrameView view;
    VideoScene() {
        const Layout layout = defaultConfig().layout;
        SynthSession session(layout, SynthOptions{});
        yuyv.resize(static_cast<std::size_t>(kW) * kH * 2);
        session.render(session.calibrationLength(layout, SynthOptions{}) + 10, yuyv);
        view.format = PixelFormat::Yuyv;
        view.width = kW;
        view.height = kH;
        view.plane[0] = yuyv.data();
        view.stride[0] = kW * 2;
    }
};

const VideoScene& scene() {
    static const VideoScene s;
    return s;
}

void BM_Copy(benchmark::State& state) {
    std::vector<std::uint8_t> slot(frameBytes(PixelFormat::Yuyv, kW, kH));
    for (auto _ : state) {
        FrameView v = copyFrame(scene().view, slot);
        benchmark::DoNotOptimize(v);
        benchmark::ClobberMemory();
    }
}
BENCHMARK(BM_Copy)->Name("Video/copy/1280x720")->Unit(benchmark::kMicrosecond);

void BM_Scale(benchmark::State& state) {
    FrameScaler scaler;
    for (auto _ : state) {
        Nv12View v = scaler.scale(scene().view, kOutW, kOutH);
        benchmark::DoNotOptimize(v);
    }
}
BENCHMARK(BM_Scale)->Name("Video/scale/1280x720_640")->Unit(benchmark::kMicrosecond);

void BM_Encode(benchmark::State& state) {
    FrameScaler scaler;
    JpegEncoder encoder(kQuality);
    const Nv12View small = scaler.scale(scene().view, kOutW, kOutH);
    std::size_t bytes = 0;
    for (auto _ : state) bytes = encoder.encodeNv12(small, kOutW, kOutH).size();
    state.counters["jpeg_kb"] = static_cast<double>(bytes) / 1024.0;
}
BENCHMARK(BM_Encode)->Name("Video/encode/640x360")->Unit(benchmark::kMicrosecond);

void BM_ScaleEncode(benchmark::State& state) {
    FrameScaler scaler;
    JpegEncoder encoder(kQuality);
    std::size_t bytes = 0;
    for (auto _ : state) {
        const Nv12View small = scaler.scale(scene().view, kOutW, kOutH);
        bytes = encoder.encodeNv12(small, kOutW, kOutH).size();
    }
    state.counters["jpeg_kb"] = static_cast<double>(bytes) / 1024.0;
}
BENCHMARK(BM_ScaleEncode)->Name("Video/scale_encode/1280x720_640")->Unit(benchmark::kMicrosecond);

void BM_ScaleEncodeViaBgr(benchmark::State& state) {
    FrameScaler scaler;
    JpegEncoder encoder(kQuality);
    cv::Mat bgr;
    for (auto _ : state) {
        const Nv12View s = scaler.scale(scene().view, kOutW, kOutH);
        const cv::Mat y(s.height, s.width, CV_8UC1, const_cast<std::uint8_t*>(s.y),
                        static_cast<std::size_t>(s.y_stride));
        const cv::Mat uv(s.height / 2, s.width / 2, CV_8UC2, const_cast<std::uint8_t*>(s.uv),
                         static_cast<std::size_t>(s.uv_stride));
        cv::cvtColorTwoPlane(y, uv, bgr, cv::COLOR_YUV2BGR_NV12);
        benchmark::DoNotOptimize(
            encoder.encodeBgr(bgr.data, static_cast<int>(bgr.step), bgr.cols, bgr.rows).size());
    }
}
BENCHMARK(BM_ScaleEncodeViaBgr)
    ->Name("Video/scale_encode/1280x720_640/via_bgr")
    ->Unit(benchmark::kMicrosecond);

void BM_File(benchmark::State& state) {
    const auto path = std::filesystem::temp_directory_path() /
                      ("facebox_bench_video_" + std::to_string(::getpid()) + ".mov");
    ReferenceVideoOptions o;
    o.path = path.string();
    o.width = kW;
    o.height = kH;
    o.out_width = kOutW;
    o.start = Timecode{1, 0, 0, 0, 0.0F, 30};
    o.slots = 1;
    ReferenceVideo video(o);
    std::int64_t t = 0;
    for (auto _ : state) {
        // One slot: an offer is accepted once the previous frame is written.
        while (!video.offer(scene().view, t)) std::this_thread::yield();
        t += 33'333'333;
    }
    const ReferenceVideoStats s = video.close();
    state.counters["dropped_while_waiting"] = static_cast<double>(s.dropped);
    state.counters["kb_per_frame"] =
        s.written > 0 ? static_cast<double>(s.bytes) / 1024.0 / static_cast<double>(s.written) : 0;
    std::filesystem::remove(path);
}
BENCHMARK(BM_File)->Name("Video/file/1280x720_640")->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace facebox::bench
