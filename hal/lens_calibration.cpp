// Checkerboard detection and lens calibration (hal/lens_calibration.hpp) with OpenCV calib3d.
#include "hal/lens_calibration.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <string>

#include "pipeline/error.hpp"

namespace facebox {
namespace {

// The luma plane as an 8-bit image: a view of the Y plane for the planar formats, a copy of
// every other byte for packed YUYV.
cv::Mat luma(const FrameView& f) {
    if (f.format != PixelFormat::Yuyv) {
        return cv::Mat(f.height, f.width, CV_8UC1, const_cast<std::uint8_t*>(f.plane[0]),
                       static_cast<std::size_t>(f.stride[0]));
    }
    cv::Mat grey(f.height, f.width, CV_8UC1);
    const int stride = f.stride[0] > 0 ? f.stride[0] : 2 * f.width;
    for (int y = 0; y < f.height; ++y) {
        const std::uint8_t* row = f.plane[0] + static_cast<std::ptrdiff_t>(y) * stride;
        auto* out = grey.ptr<std::uint8_t>(y);
        for (int x = 0; x < f.width; ++x) out[x] = row[2 * x];
    }
    return grey;
}

}  // namespace

bool findBoard(const FrameView& frame, BoardSize board, std::vector<Vec2>& corners) {
    const cv::Mat grey = luma(frame);
    const cv::Size size(board.cols, board.rows);
    std::vector<cv::Point2f> found;
    // FAST_CHECK gives up quickly on frames without a board (most of a recording may be
    // those); adaptive thresholding and normalising cope with uneven light on the board.
    if (!cv::findChessboardCorners(grey, size, found,
                                   cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE |
                                       cv::CALIB_CB_FAST_CHECK)) {
        return false;
    }
    // Sub-pixel refinement in an 11x11 window: the corners the calibration needs to be good
    // to a tenth of a pixel, findChessboardCorners alone gives about half a pixel.
    cv::cornerSubPix(grey, found, cv::Size(5, 5), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001));
    corners.clear();
    for (const cv::Point2f& p : found) corners.push_back({p.x, p.y});
    return true;
}

LensCalibration calibrateLens(const std::vector<std::vector<Vec2>>& views, BoardSize board,
                              double square_mm, int width, int height, LensConfig::Model model) {
    if (views.size() < 3) {
        throw Error("lens calibration needs at least 3 views of the board, got " +
                    std::to_string(views.size()));
    }
    // The board's corners on its own plane (z = 0), row by row as findChessboardCorners
    // orders them; square_mm only scales the poses, not the intrinsics.
    std::vector<cv::Point3f> plane;
    for (int r = 0; r < board.rows; ++r) {
        for (int c = 0; c < board.cols; ++c) {
            plane.emplace_back(static_cast<float>(c * square_mm), static_cast<float>(r * square_mm),
                               0.0F);
        }
    }
    std::vector<std::vector<cv::Point3f>> object(views.size(), plane);
    std::vector<std::vector<cv::Point2f>> image;
    for (const std::vector<Vec2>& v : views) {
        std::vector<cv::Point2f> pts;
        for (const Vec2& p : v) pts.emplace_back(p.x, p.y);
        image.push_back(std::move(pts));
    }
    const cv::Size size(width, height);
    LensCalibration out;
    out.views = static_cast<int>(views.size());
    out.lens.model = model;
    try {
        std::vector<cv::Mat> rvecs, tvecs;
        if (model == LensConfig::Model::Fisheye) {
            cv::Matx33d k = cv::Matx33d::eye();
            cv::Vec4d d;
            out.rms_px = cv::fisheye::calibrate(
                object, image, size, k, d, rvecs, tvecs,
                cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW,
                cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-10));
            out.lens.fx = k(0, 0);
            out.lens.fy = k(1, 1);
            out.lens.cx = k(0, 2);
            out.lens.cy = k(1, 2);
            out.lens.k1 = d[0];
            out.lens.k2 = d[1];
            out.lens.k3 = d[2];
            out.lens.k4 = d[3];
        } else {
            cv::Mat k = cv::Mat::eye(3, 3, CV_64F);
            cv::Mat d = cv::Mat::zeros(1, 5, CV_64F);
            out.rms_px = cv::calibrateCamera(object, image, size, k, d, rvecs, tvecs);
            out.lens.fx = k.at<double>(0, 0);
            out.lens.fy = k.at<double>(1, 1);
            out.lens.cx = k.at<double>(0, 2);
            out.lens.cy = k.at<double>(1, 2);
            out.lens.k1 = d.at<double>(0);
            out.lens.k2 = d.at<double>(1);
            out.lens.p1 = d.at<double>(2);
            out.lens.p2 = d.at<double>(3);
            out.lens.k3 = d.at<double>(4);
        }
    } catch (const cv::Exception& e) {
        throw Error(std::string("lens calibration failed (OpenCV): ") + e.what());
    }
    return out;
}

}  // namespace facebox
