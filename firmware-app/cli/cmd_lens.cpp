// `facebox lens --input SRC --board 9x6 --square MM`: measures the camera's lens from a
// recording of a checkerboard moved in front of it (hal/lens_calibration.hpp: OpenCV calib3d)
// and prints the [camera.lens] block for facebox.toml, with its RMS reprojection error.
// Progress and findings on stderr, the block alone on stdout (so `>> facebox.toml` works).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/cli/progress.hpp"
#include "hal/frame_source.hpp"
#include "hal/lens.hpp"
#include "hal/lens_calibration.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

// Fewer views than this leave the distortion poorly determined (each view constrains the
// focal length and the centre only through the board's tilt); more than kMaxViews add
// little and make calibrateCamera slow, so they are thinned evenly over the recording.
constexpr int kMinViews = 5;
constexpr int kMaxViews = 60;

struct LensArgs {
    std::string input;
    std::string board = "9x6";
    double square_mm = 0.0;
    std::string model = "pinhole";
    int every = 5;
    int width = 1280;
    int height = 720;
    bool quiet = false;
};

BoardSize parseBoard(const std::string& text) {
    BoardSize b;
    char x = 0;
    char extra = 0;
    if (std::sscanf(text.c_str(), "%d%c%d%c", &b.cols, &x, &b.rows, &extra) != 3 ||
        (x != 'x' && x != 'X') || b.cols < 2 || b.rows < 2 || b.cols > 100 || b.rows > 100) {
        throw Error("--board " + text +
                    ": expected COLSxROWS, the board's inner corners (a board of 10x7 squares "
                    "is 9x6), each 2..100");
    }
    return b;
}

// yuyv:PATH without a size gets --width x --height (a raw file does not say its size).
std::string withSize(const std::string& spec, int width, int height) {
    if (spec.rfind("yuyv:", 0) != 0) return spec;
    const auto slash = spec.rfind('/');
    const auto at = spec.rfind('@');
    if (at != std::string::npos && (slash == std::string::npos || at > slash)) return spec;
    return spec + "@" + std::to_string(width) + "x" + std::to_string(height);
}

int runLens(const LensArgs& a) {
    const BoardSize board = parseBoard(a.board);
    if (!(a.square_mm > 0.0)) throw Error("--square: the square size in mm must be > 0");
    if (a.model != "pinhole" && a.model != "fisheye") {
        throw Error("--model " + a.model + ": expected pinhole or fisheye");
    }
    const LensConfig::Model model =
        a.model == "fisheye" ? LensConfig::Model::Fisheye : LensConfig::Model::Pinhole;
    SourceOptions options;
    options.width = a.width;
    options.height = a.height;
    options.loop = false;
    const std::string spec = withSize(a.input, a.width, a.height);
    auto source = openSource(spec, options);
    const SourceInfo info = source->info();

    Progress progress("lens", info.frames, !a.quiet);
    std::vector<std::vector<Vec2>> views;
    std::vector<Vec2> corners;
    FrameView frame;
    std::int64_t n = 0;
    int checked = 0;
    for (;;) {
        const ReadStatus st = source->read(frame);
        if (st == ReadStatus::End) break;
        if (st == ReadStatus::Truncated) break;  // a cut recording: use what came before
        if (st == ReadStatus::BadFrame) {
            ++n;
            continue;
        }
        if (n % a.every == 0) {
            ++checked;
            if (findBoard(frame, board, corners)) views.push_back(corners);
        }
        ++n;
        progress.update(n);
    }
    progress.finish(n);
    if (n == 0) throw Error(a.input + ": no frames");
    const std::string what = std::to_string(board.cols) + "x" + std::to_string(board.rows);
    if (views.empty()) {
        throw Error("no " + what + " board found in any of the " + std::to_string(checked) +
                    " frames checked (--board counts inner corners: a board of 10x7 squares "
                    "is 9x6; the whole board must be in the picture)");
    }
    if (static_cast<int>(views.size()) < kMinViews) {
        throw Error("the " + what + " board was found in only " + std::to_string(views.size()) +
                    " of " + std::to_string(checked) + " frames checked; need at least " +
                    std::to_string(kMinViews) +
                    " views, the board tilted different ways and reaching the frame's corners "
                    "(or a smaller --every)");
    }
    if (static_cast<int>(views.size()) > kMaxViews) {
        std::vector<std::vector<Vec2>> thinned;
        for (int i = 0; i < kMaxViews; ++i) {
            thinned.push_back(
                std::move(views[views.size() * static_cast<std::size_t>(i) / kMaxViews]));
        }
        views = std::move(thinned);
    }
    if (!a.quiet) {
        std::fprintf(stderr,
                     "lens: board found in %d of %d frames checked; calibrating with %zu "
                     "views\n",
                     static_cast<int>(views.size()), checked, views.size());
    }
    const LensCalibration cal =
        calibrateLens(views, board, a.square_mm, info.width, info.height, model);
    std::printf("# facebox lens: %s, %s board of %g mm squares, %dx%d\n", a.input.c_str(),
                what.c_str(), a.square_mm, info.width, info.height);
    std::fputs(lensToml(cal.lens).c_str(), stdout);
    std::printf("# RMS reprojection error: %.3f px over %d views\n", cal.rms_px, cal.views);
    if (!a.quiet && cal.rms_px > 1.0) {
        std::fprintf(stderr,
                     "lens: warning: RMS reprojection error %.2f px is high (a good "
                     "calibration is well under 0.5 px): a blurred or bent board, or "
                     "the wrong model?\n",
                     cal.rms_px);
    }
    return kExitOk;
}

}  // namespace

void addLensCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<LensArgs>();
    CLI::App* cmd = app.add_subcommand(
        "lens", "Measure the lens from checkerboard footage; prints the [camera.lens] block.");
    cmd->add_option("--input", args->input,
                    "source: yuyv:PATH@WxH, a video file or an image "
                    "pattern, of a checkerboard moved in front of the "
                    "camera (tilted every way, reaching the corners)")
        ->required();
    cmd->add_option("--board", args->board,
                    "inner corners COLSxROWS (a board of 10x7 squares "
                    "is 9x6)")
        ->capture_default_str();
    cmd->add_option("--square", args->square_mm, "side of one square, mm")->required();
    cmd->add_option("--model", args->model, "pinhole (k1, k2, p1, p2, k3) or fisheye (k1..k4)")
        ->capture_default_str();
    cmd->add_option("--every", args->every, "look for the board in every Nth frame")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    cmd->add_option("--width", args->width, "frame width of a yuyv:PATH without @WxH")
        ->check(CLI::Range(2, 8192))
        ->capture_default_str();
    cmd->add_option("--height", args->height, "frame height of a yuyv:PATH without @WxH")
        ->check(CLI::Range(1, 8192))
        ->capture_default_str();
    cmd->add_flag("--quiet,-q", args->quiet, "no progress on stderr");
    cmd->footer(
        "Prints to stdout, for facebox.toml:\n"
        "  [camera.lens] model, fx, fy, cx, cy and the distortion\n"
        "  # RMS reprojection error: X px over N views\n"
        "Marker centres are then undistorted before smoothing and solving; calibrate "
        "again after adding or changing [camera.lens] (docs/CONFIG.md).");
    cmd->callback([args, &exit_code] { exit_code = runLens(*args); });
}

}  // namespace facebox
