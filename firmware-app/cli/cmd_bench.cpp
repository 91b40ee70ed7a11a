// `facebox bench`: per-stage timing of the real pipeline on preloaded frames, and of a naive
// OpenCV implementation of the same method on the same frames in the same run (SPEC 2).
//
// Method: N frames are read from SRC into memory first (I/O is not timed); one warm-up pass
// runs over them; then each frame is processed once and every stage is timed with the steady
// clock (the stage times come from Pipeline::process itself). The naive pipeline is what a
// first OpenCV version would do: convert the whole frame to RGB (cv::cvtColor), build the
// whole-frame blue and green distance images in float, take cv::moments of each marker's
// window of the distance image (window at the last position), and solve each region by
// unconstrained least squares (cv::solve, SVD) clamped to [0, 1]. `--cpu K` pins the process
// to one core, as docs/PERFORMANCE.md recommends.
//
// The floor: the tracker is memory-bound (docs/PERFORMANCE.md), so its cost is set against
// merely reading every byte of the configured windows once, on the same frames in the same
// run: each marker's configured window centred where the pipeline tracked it, its bytes
// summed eight at a time (the loop the compiler vectorises; nothing is keyed). The tracker is
// reported as a multiple of that floor, with the bytes it read per frame (Tracker::bytesRead,
// every kernel call counted) against the configured windows' bytes, and as a multiple of the
// floor of the windows it really read (Tracker::windowsRead: each kernel call's window, as
// often as it was read, summed the same way on the same frames).
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/cli/offline.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "hal/lens.hpp"
#include "pipeline/calibration.hpp"
#include "pipeline/chroma_key.hpp"
#include "pipeline/error.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {
namespace {

struct BenchArgs {
    std::string config;
    std::string profile;
    std::string input;
    int frames = 300;
    int cpu = -1;
    bool json = false;
};

struct Stat {
    double median_us = 0;
    double p99_us = 0;
};

// Sum of the bytes of a window of a YUYV frame, 8 at a time: the floor's read.
std::uint64_t sumWindow(const FrameView& f, const Rect& r) {
    std::uint64_t lanes = 0;
    std::uint64_t tail = 0;
    const std::size_t bytes = 2 * static_cast<std::size_t>(r.width());
    for (int y = r.y0; y < r.y1; ++y) {
        const std::uint8_t* row = f.plane[0] + static_cast<std::size_t>(y) * f.stride[0] + 2 * r.x0;
        std::size_t i = 0;
        for (; i + 8 <= bytes; i += 8) {
            std::uint64_t w;
            std::memcpy(&w, row + i, 8);
            // Bytes to 16-bit lanes (never overflows within a window of < 256 rows of 8-byte words).
            lanes += (w & 0x00FF00FF00FF00FFULL) + ((w >> 8) & 0x00FF00FF00FF00FFULL);
        }
        for (; i < bytes; ++i) tail += row[i];
    }
    std::uint64_t sum = tail;
    for (int k = 0; k < 4; ++k) sum += (lanes >> (16 * k)) & 0xFFFFU;
    return sum;
}

Stat statOf(std::vector<double> ns) {
    if (ns.empty()) return {};
    std::sort(ns.begin(), ns.end());
    const auto at = [&](double q) {
        return ns[std::min(ns.size() - 1, static_cast<std::size_t>(q * (ns.size() - 1) + 0.5))];
    };
    return {at(0.5) / 1000.0, at(0.99) / 1000.0};
}

std::int64_t nowNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// The naive reference: whole-frame conversions, full distance images, cv::moments, cv::solve.
class NaiveOpenCv {
public:
    NaiveOpenCv(const Layout& layout, const TrackingParams& tracking, const Profile& profile)
        : layout_(layout), tracking_(tracking), rest_(profile.rest), positions_(profile.rest) {
        for (std::size_t r = 0; r < layout.regions.size(); ++r) {
            const Eigen::MatrixXd b = regionBasis(layout, profile, static_cast<int>(r));
            cv::Mat m(static_cast<int>(b.rows()), static_cast<int>(b.cols()), CV_64F);
            for (int i = 0; i < m.rows; ++i)
                for (int j = 0; j < m.cols; ++j) m.at<double>(i, j) = b(i, j);
            bases_.push_back(m);
            markers_.push_back(layout.regionMarkers(static_cast<int>(r)));
            blendshapes_.push_back(layout.regionBlendshapes(static_cast<int>(r)));
        }
        weights_.assign(layout.blendshapes.size(), 0.0F);
    }

    void reset() { positions_ = rest_; }

    void process(const FrameView& f) {
        const cv::Mat yuyv(f.height, f.width, CV_8UC2, const_cast<std::uint8_t*>(f.plane[0]),
                           static_cast<std::size_t>(f.stride[0]));
        cv::cvtColor(yuyv, bgr_, cv::COLOR_YUV2BGR_YUY2);
        bgr_.convertTo(bgrf_, CV_32FC3, 1.0 / 255.0);
        cv::split(bgrf_, channels_);
        const double lo = tracking_.threshold_low;
        const double scale = 1.0 / (tracking_.threshold_high - tracking_.threshold_low);
        blue_ = (2.0 * channels_[0] - channels_[2] - channels_[1] - lo) * scale;
        green_ = (2.0 * channels_[1] - channels_[2] - channels_[0] - lo) * scale;
        for (cv::Mat* d : {&blue_, &green_}) {
            cv::threshold(*d, *d, 1.0, 1.0, cv::THRESH_TRUNC);
            cv::threshold(*d, *d, 0.0, 0.0, cv::THRESH_TOZERO);
        }
        for (std::size_t i = 0; i < layout_.markers.size(); ++i) {
            const MarkerDef& m = layout_.markers[i];
            const Rect r = centredWindow(positions_[i], m.window_w, m.window_h, f.width, f.height);
            if (r.empty()) continue;
            const cv::Mat& d = m.color == MarkerColor::Blue ? blue_ : green_;
            const cv::Moments mo = cv::moments(d(cv::Rect(r.x0, r.y0, r.width(), r.height())));
            if (mo.m00 < tracking_.min_mass) continue;
            positions_[i] = Vec2{static_cast<float>(r.x0 + mo.m10 / mo.m00),
                                 static_cast<float>(r.y0 + mo.m01 / mo.m00)};
        }
        for (std::size_t g = 0; g < bases_.size(); ++g) {
            cv::Mat o(bases_[g].rows, 1, CV_64F);
            for (std::size_t k = 0; k < markers_[g].size(); ++k) {
                const int mi = markers_[g][k];
                o.at<double>(static_cast<int>(2 * k)) = positions_[mi].x - rest_[mi].x;
                o.at<double>(static_cast<int>(2 * k + 1)) = positions_[mi].y - rest_[mi].y;
            }
            cv::Mat w;
            cv::solve(bases_[g], o, w, cv::DECOMP_SVD);
            for (std::size_t k = 0; k < blendshapes_[g].size(); ++k) {
                weights_[blendshapes_[g][k]] =
                    std::clamp(static_cast<float>(w.at<double>(static_cast<int>(k))), 0.0F, 1.0F);
            }
        }
    }

private:
    const Layout& layout_;
    TrackingParams tracking_;
    std::vector<Vec2> rest_, positions_;
    std::vector<cv::Mat> bases_;
    std::vector<std::vector<int>> markers_, blendshapes_;
    std::vector<float> weights_;
    cv::Mat bgr_, bgrf_, blue_, green_;
    std::vector<cv::Mat> channels_;
};

int runBench(const BenchArgs& a) {
    if (a.cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(a.cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            throw Error("--cpu " + std::to_string(a.cpu) + ": cannot pin to that core");
        }
    }
    const Config config = loadConfig(a.config);
    auto profile = std::make_shared<Profile>(loadProfile(a.profile));
    checkProfileFits(*profile, config, a.profile);
    auto source = openOfflineInput(config, a.input);

    // Preload: frames copied out of the source so no I/O is timed.
    std::vector<std::vector<std::uint8_t>> store;
    std::vector<FrameView> frames;
    FrameView v;
    while (static_cast<int>(frames.size()) < a.frames && source->read(v) == ReadStatus::Ok) {
        if (v.format != PixelFormat::Yuyv) throw Error("bench needs a YUYV source");
        store.emplace_back(v.plane[0], v.plane[0] + static_cast<std::size_t>(v.stride[0]) * v.height);
        frames.push_back(v);
    }
    if (frames.empty()) throw Error(a.input + ": no frames");
    for (std::size_t i = 0; i < frames.size(); ++i) frames[i].plane[0] = store[i].data();

    const auto lens = makeLens(config.camera);
    Pipeline pipeline(config.layout, config.pipeline, lens.get());
    pipeline.setProfile(profile, true);
    FrameResult result = pipeline.makeResult();
    for (const FrameView& f : frames) pipeline.process(f, result);  // warm-up
    pipeline.reset();
    std::vector<double> track, eyes, smooth, solve, total, naive, floor, markers_only;
    const std::size_t n_markers = config.layout.markers.size();
    std::vector<Rect> windows(frames.size() * n_markers);
    std::vector<double> bytes_read;
    // The windows the tracker read, frame by frame (reads[fi] .. reads[fi + 1] in read_rects).
    std::vector<Rect> read_rects;
    std::vector<std::size_t> reads{0};
    std::size_t reads_dropped = 0;
    double window_bytes = 0;
    for (std::size_t fi = 0; fi < frames.size(); ++fi) {
        const FrameView& f = frames[fi];
        const std::int64_t t0 = nowNs();
        pipeline.process(f, result);
        total.push_back(static_cast<double>(nowNs() - t0));
        markers_only.push_back(total.back() - static_cast<double>(result.eyes_ns));
        track.push_back(static_cast<double>(result.track_ns));
        eyes.push_back(static_cast<double>(result.eyes_ns));
        smooth.push_back(static_cast<double>(result.smooth_ns));
        solve.push_back(static_cast<double>(result.solve_ns));
        bytes_read.push_back(static_cast<double>(pipeline.tracker().bytesRead()));
        const auto rects = pipeline.tracker().windowsRead();
        read_rects.insert(read_rects.end(), rects.begin(), rects.end());
        reads.push_back(read_rects.size());
        reads_dropped += pipeline.tracker().windowsDropped();
        for (std::size_t i = 0; i < n_markers; ++i) {
            const MarkerDef& m = config.layout.markers[i];
            const Rect r = centredWindow(result.markers[i].pos, m.window_w, m.window_h, f.width, f.height);
            windows[fi * n_markers + i] = r;
            window_bytes += r.empty() ? 0.0 : 2.0 * r.width() * r.height();
        }
    }
    window_bytes /= static_cast<double>(frames.size());
    // The floor, on the same frames: warm-up pass, then timed.
    volatile std::uint64_t sink = 0;
    for (int pass = 0; pass < 2; ++pass) {
        for (std::size_t fi = 0; fi < frames.size(); ++fi) {
            const std::int64_t t0 = nowNs();
            std::uint64_t s = 0;
            for (std::size_t i = 0; i < n_markers; ++i) s += sumWindow(frames[fi], windows[fi * n_markers + i]);
            sink = sink + s;
            if (pass == 1) floor.push_back(static_cast<double>(nowNs() - t0));
        }
    }
    // The floor of the windows the tracker really read, each as often as it read it.
    std::vector<double> floor_read;
    for (int pass = 0; pass < 2; ++pass) {
        for (std::size_t fi = 0; fi < frames.size(); ++fi) {
            const std::int64_t t0 = nowNs();
            std::uint64_t s = 0;
            for (std::size_t k = reads[fi]; k < reads[fi + 1]; ++k) s += sumWindow(frames[fi], read_rects[k]);
            sink = sink + s;
            if (pass == 1) floor_read.push_back(static_cast<double>(nowNs() - t0));
        }
    }
    NaiveOpenCv reference(config.layout, config.pipeline.tracking, *profile);
    for (const FrameView& f : frames) reference.process(f);  // warm-up
    reference.reset();
    for (const FrameView& f : frames) {
        const std::int64_t t0 = nowNs();
        reference.process(f);
        naive.push_back(static_cast<double>(nowNs() - t0));
    }
    const Stat st_total = statOf(total), st_naive = statOf(naive), st_floor = statOf(floor);
    const Stat st_track = statOf(track);
    const double of_floor = st_floor.median_us > 0 ? st_track.median_us / st_floor.median_us : 0.0;
    std::sort(bytes_read.begin(), bytes_read.end());
    const double bytes_median = bytes_read[bytes_read.size() / 2];
    const double speedup = st_total.median_us > 0 ? st_naive.median_us / st_total.median_us : 0.0;
    // The naive pipeline measures no eyes: the like-for-like figure leaves them out.
    const Stat st_markers = statOf(markers_only);
    const double speedup_markers =
        st_markers.median_us > 0 ? st_naive.median_us / st_markers.median_us : 0.0;
    const Stat st_floor_read = statOf(floor_read);
    const double floor_read_us = st_floor_read.median_us;
    const double of_floor_read = floor_read_us > 0 ? st_track.median_us / floor_read_us : 0.0;
    const std::pair<const char*, Stat> stages[] = {{"track", st_track},
                                                   {"eyes", statOf(eyes)},
                                                   {"smooth", statOf(smooth)},
                                                   {"solve", statOf(solve)}};
    if (a.json) {
        nlohmann::json j;
        j["frames"] = frames.size();
        for (const auto& [name, s] : stages) j["stages"][name] = {{"median_us", s.median_us}, {"p99_us", s.p99_us}};
        j["total"] = {{"median_us", st_total.median_us}, {"p99_us", st_total.p99_us}};
        j["opencv_naive"] = {{"median_us", st_naive.median_us}, {"p99_us", st_naive.p99_us}};
        j["speedup"] = speedup;
        j["speedup_without_eyes"] = speedup_markers;
        j["floor"] = {{"median_us", st_floor.median_us}, {"p99_us", st_floor.p99_us},
                      {"window_bytes", window_bytes}};
        j["track_over_floor"] = of_floor;
        j["track_bytes_read"] = {{"median", bytes_median},
                                 {"of_windows",
                                  window_bytes > 0 ? bytes_median / window_bytes : 0.0},
                                 {"floor_us", floor_read_us},
                                 {"floor_p99_us", st_floor_read.p99_us},
                                 {"windows", static_cast<double>(read_rects.size()) /
                                                 static_cast<double>(frames.size())},
                                 {"windows_not_listed", reads_dropped},
                                 {"track_over_floor", of_floor_read}};
        std::printf("%s\n", j.dump().c_str());
        return kExitOk;
    }
    std::printf("facebox bench: %zu frames %dx%d, %zu markers, %zu blendshapes, kernel %s\n",
                frames.size(), config.camera.width, config.camera.height,
                config.layout.markers.size(), config.layout.blendshapes.size(),
                activeChromaKernels().name);
    std::printf("%-14s %10s %10s\n", "stage", "median us", "p99 us");
    for (const auto& [name, s] : stages) std::printf("%-14s %10.2f %10.2f\n", name, s.median_us, s.p99_us);
    std::printf("%-14s %10.2f %10.2f\n", "total", st_total.median_us, st_total.p99_us);
    std::printf("%-14s %10.2f %10.2f\n", "opencv_naive", st_naive.median_us, st_naive.p99_us);
    std::printf("%-14s %10.2f %10.2f\n", "floor", st_floor.median_us, st_floor.p99_us);
    std::printf("speedup %.1fx (%.1fx without the eyes, which the naive pipeline does not "
                "measure)\n",
                speedup, speedup_markers);
    std::printf("track %.2fx the floor (reading the configured windows once, %.0f bytes); "
                "tracker read %.0f bytes per frame (median), %.0f %% of those\n",
                of_floor, window_bytes, bytes_median,
                window_bytes > 0 ? 100.0 * bytes_median / window_bytes : 0.0);
    std::printf("track %.2fx the floor of the windows it read (%.2f us, %.1f windows a frame%s)\n",
                of_floor_read, floor_read_us,
                static_cast<double>(read_rects.size()) / static_cast<double>(frames.size()),
                reads_dropped > 0 ? ", some not listed" : "");
    return kExitOk;
}

}  // namespace

void addBenchCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<BenchArgs>();
    CLI::App* cmd = app.add_subcommand(
        "bench", "Per-stage timing (median, p99) of the pipeline on preloaded frames, beside a "
                 "naive OpenCV implementation of the same method on the same frames.");
    cmd->add_option("--config", args->config, "config file (facebox.toml)")->required();
    cmd->add_option("--profile", args->profile, "profile made by calibrate")->required();
    cmd->add_option("--input", args->input, "source (YUYV: yuyv:PATH@WxH or demo:)")->required();
    cmd->add_option("--frames", args->frames, "frames to preload and time (default 300)")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--cpu", args->cpu, "pin to this CPU core while timing");
    cmd->add_flag("--json", args->json, "print one JSON object (SPEC section 2 shape)");
    cmd->callback([args, &exit_code] { exit_code = runBench(*args); });
}

}  // namespace facebox
