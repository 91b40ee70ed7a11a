// Video files and image sequences through OpenCV's VideoCapture (FFmpeg for files, its image
// reader for patterns like frames/%05d.png). Decoded BGR frames are converted to YUYV so the
// pipeline sees the same format as from a UVC camera.
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "hal/frame_source.hpp"
#include "pipeline/error.hpp"
#include "pipeline/limits.hpp"

namespace facebox {
namespace {

class OpenCvSource final : public FrameSource {
public:
    OpenCvSource(const std::string& spec, double fallback_fps) {
        const bool pattern = spec.find('%') != std::string::npos;
        if (!pattern && !std::filesystem::exists(spec)) {
            throw Error(spec + ": no such file (sources: demo:, yuyv:PATH@WxH, a video file or "
                               "an image pattern like frames/%05d.png)");
        }
        if (!pattern) checkInputFileType(spec, spec);
        const int api = pattern ? cv::CAP_IMAGES : cv::CAP_ANY;
        if (!capture_.open(spec, api) || !capture_.isOpened()) {
            throw Error(spec + ": cannot open as a video or image sequence");
        }
        const double fps = capture_.get(cv::CAP_PROP_FPS);
        info_.fps = (std::isfinite(fps) && fps > 0.0) ? fps : fallback_fps;
        const double count = capture_.get(cv::CAP_PROP_FRAME_COUNT);
        info_.frames = count > 0 ? static_cast<std::int64_t>(count) : -1;
        info_.width = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH));
        info_.height = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT));
        if (info_.width <= 0 || info_.height <= 0 || info_.width > kMaxFrameSide ||
            info_.height > kMaxFrameSide) {
            throw Error(spec + ": frame size " + std::to_string(info_.width) + "x" +
                        std::to_string(info_.height) + " is not 1 to " +
                        std::to_string(kMaxFrameSide) + " pixels each way");
        }
        if (info_.width % 2 != 0) {
            throw Error(spec + ": frame width " + std::to_string(info_.width) +
                        " is odd; YUYV needs an even width");
        }
        info_.description = (pattern ? "image sequence " : "video file ") + spec + ", " +
                            std::to_string(info_.width) + "x" + std::to_string(info_.height);
        yuyv_.resize(static_cast<std::size_t>(info_.width) * info_.height * 2);
    }

    [[nodiscard]] const SourceInfo& info() const override { return info_; }

    ReadStatus read(FrameView& frame) override {
        if (!capture_.read(bgr_) || bgr_.empty()) return ReadStatus::End;
        if (bgr_.type() != CV_8UC3 || bgr_.cols != info_.width || bgr_.rows != info_.height) {
            ++next_;
            return ReadStatus::BadFrame;
        }
        bgrToYuyv(bgr_.ptr<std::uint8_t>(0), static_cast<int>(bgr_.step[0]), info_.width,
                  info_.height, yuyv_.data());
        frame = FrameView{};
        frame.format = PixelFormat::Yuyv;
        frame.width = info_.width;
        frame.height = info_.height;
        frame.plane[0] = yuyv_.data();
        frame.stride[0] = info_.width * 2;
        frame.sequence = next_;
        frame.timestamp_ns = static_cast<std::int64_t>(static_cast<double>(next_) * 1e9 / info_.fps);
        ++next_;
        return ReadStatus::Ok;
    }

private:
    cv::VideoCapture capture_;
    cv::Mat bgr_;
    std::vector<std::uint8_t> yuyv_;
    SourceInfo info_;
    std::uint64_t next_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> openOpenCvSource(const std::string& spec, double fallback_fps) {
    return std::make_unique<OpenCvSource>(spec, fallback_fps);
}

}  // namespace facebox
