// Lens calibration from checkerboard footage (`facebox lens`): the board's inner corners found
// in a frame (cv::findChessboardCorners on the luma, refined with cv::cornerSubPix), and the
// camera's intrinsics and distortion from many views of it (cv::calibrateCamera, or
// cv::fisheye::calibrate), as a [camera.lens].
#pragma once

#include <vector>

#include "hal/camera_config.hpp"
#include "pipeline/types.hpp"

namespace facebox {

struct BoardSize {
    int cols = 9;  // inner corners per row
    int rows = 6;  // inner corners per column
};

// The board's cols x rows inner corners in `frame` (image pixels, row by row), or false when
// the whole board is not seen. Any FrameView format (only the luma is read).
bool findBoard(const FrameView& frame, BoardSize board, std::vector<Vec2>& corners);

struct LensCalibration {
    LensConfig lens;
    double rms_px = 0.0;  // RMS reprojection error over every corner of every view
    int views = 0;
};

// Intrinsics and distortion from `views` (each a findBoard() result) of a board with
// `square_mm` squares, in frames of width x height. Throws facebox::Error with fewer than 3
// views or when OpenCV fails.
LensCalibration calibrateLens(const std::vector<std::vector<Vec2>>& views, BoardSize board,
                              double square_mm, int width, int height, LensConfig::Model model);

}  // namespace facebox
