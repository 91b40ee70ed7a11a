// Eye measurement: the pupil/iris centre, the eyelids and a confidence, per eye, per frame,
// from the luma inside an eye window of the helmet camera's frame.
//
// Input: a frame (any PixelFormat: only the Y plane is read) and the eye's window (clipped to
// the frame; a window larger than the measurer's maximum is measured in its centre part).
// Output: an EyeObservation in frame pixels, sub-pixel (pipeline/types.hpp convention).
//
// How (eyes.cpp has the reasons):
//  1. The window's luma levels, from a histogram of a subsampled copy (3x3 for irises of 9 px
//     radius or more, 2x2 from 6 px, else every pixel): the dark level (2nd percentile:
//     iris, pupil, lashes; at most 25 above the 0.5th, for a window much larger than the eye),
//     the skin level (median: a window is mostly skin) and the bright level (98th percentile:
//     sclera). The dark threshold is halfway from dark to skin (at least 20
//     levels under skin), the sclera threshold halfway from skin to bright (at least 12 above
//     skin); pixels far above the bright level are the specular highlight. Once clearly open
//     frames have shown the sclera's level, the sclera threshold is never below halfway from
//     skin to it: a closed eye's window has no sclera, and its lit lid must not pass for one.
//  2. The iris is found coarsely on the subsampled copy: per column the longest dark run (a
//     highlight inside it does not cut it), and the run of neighbouring columns whose dark
//     runs overlap with the largest sum of squared lengths: a disc, not the thin lash line.
//  3. Around it (a box of 1.5 expected radii + 3 px), at full resolution: the same runs with
//     sub-pixel ends (where the luma crosses the threshold), plus each row's run through the
//     centre. Their ends that border sclera are the limbus; ends that border skin, lashes or
//     the highlight are dropped. An ellipse (a conic: tilted when the gaze is diagonal) is
//     fitted to the limbus points (least squares, one pass of outlier rejection); its centre
//     is the pupil. So a lid covering the top (or bottom) of the iris does not pull the
//     centre, and neither does the highlight. Too few limbus points: the centroid of the dark
//     runs, with less confidence.
//  4. The lids in the pupil's column (3 columns averaged): from the iris walk up and down
//     through sclera, iris, highlight and lashes until skin; the crossings are the lids.
//  5. Confidence from the contrast, the iris's visible height in its centre column against its
//     expected diameter, and the fit. Below kHoldConfidence the pupil is held (the last one
//     measured with kKeepConfidence or more) and found is false: a closed or unseen eye reports
//     a blink, never a jump.
//
// Caveats: the sclera must be brighter than the skin around the eye (true under a helmet light);
// the iris's expected radius is learnt from confident frames (until the first, from the coarse
// iris's width, and before that a tenth of the window's width). Allocation-free after
// construction; one measurer per eye (it holds the pupil and the learnt radius).
#pragma once

#include <cstdint>
#include <vector>

#include "pipeline/eye_runs.hpp"
#include "pipeline/types.hpp"

namespace facebox {

struct EyeObservation {
    Vec2 pupil;                // pupil / iris centre, frame px; the held one when !found
    float upper_lid = 0.0F;    // the upper lid's y in the pupil's column, frame px: the top of
                               // its lash line (lashes are part of the lid, and a lid over the
                               // iris cannot be told from its lashes)
    float lower_lid = 0.0F;    // the lower lid's y there
    float aperture = 0.0F;     // lower_lid - upper_lid (>= 0): about the lashes' height when closed
    float iris_radius = 0.0F;  // the fitted iris's horizontal radius this frame (0: not found)
    float confidence = 0.0F;   // 0..1: 0 closed or unseen, 1 open and clearly seen
    bool found = false;        // the pupil was measured this frame (not held)
};

struct EyeMeasurerOptions {
    int max_width = 256;  // largest window measured whole, px
    int max_height = 160;
};

class EyeMeasurer {
  public:
    // Below this the pupil is not reported (the held one is); from kKeepConfidence up a
    // measured pupil becomes the one held.
    static constexpr float kHoldConfidence = 0.35F;
    static constexpr float kKeepConfidence = 0.7F;

    explicit EyeMeasurer(const EyeMeasurerOptions& options = {});

    // Measures one frame inside `window`. Allocates nothing.
    EyeObservation measure(const FrameView& frame, Rect window);
    // Adds to `rows` the frame rows the next measure() will read if the window moves little:
    // every row of the last window (nothing before the first measure()). Read first by
    // WarmRows::warm, they are not waited for one at a time.
    void rowsToRead(WarmRows& rows) const;
    // Forgets the held pupil and the learnt iris radius.
    void reset();

    [[nodiscard]] float expectedIrisRadius() const { return iris_ref_; }

  private:
    struct Levels {
        float dark = 0, skin = 0, bright = 0;
        float t_dark = 0, t_sclera = 0, t_spec = 0;
    };
    struct Blob {  // a run of columns (buffer coordinates)
        int c0 = 0, c1 = -1;
        float cx = 0, cy = 0, max_len = 0;
    };
    EyeObservation measureIn(const FrameView& frame, Rect window);
    // Every sub-th pixel of every sub-th row for the coarse pass (from the expected iris radius).
    [[nodiscard]] int subsampling() const;
    [[nodiscard]] Rect clip(const FrameView& frame, Rect window) const;
    Levels coarsePass(const FrameView& frame, Rect window, int sub, int cw, int ch);
    Rect finePass(const FrameView& frame, Rect window, Vec2 centre, const Levels& lv);
    [[nodiscard]] Levels levels(int count) const;
    // `unit`: frame pixels per buffer pixel.
    Blob findBlob(const std::uint8_t* buf, int w, int h, const Levels& lv, float min_run,
                  float unit);
    int limbusPoints(const Blob& blob, int fw, int fh, const Levels& lv);
    bool fitEllipse(int count, Vec2 origin, Vec2& centre, float& ax, float& by);
    void measureLids(const FrameView& frame, Rect window, Vec2 pupil, const Levels& lv,
                     EyeObservation& out);

    EyeMeasurerOptions options_;
    std::vector<std::uint8_t> coarse_;  // subsampled window luma
    std::vector<std::uint8_t> fine_;    // full-resolution luma around the iris
    ColumnRunState column_state_;
    std::vector<DarkRun> runs_;        // per column
    std::vector<Vec2> points_;         // limbus points
    std::vector<float> profile_;       // the pupil column's luma
    std::vector<std::uint8_t> class_;  // and its pixels' classes
    std::uint32_t hist_[256] = {};
    Rect highlight_{};       // this frame's specular highlight, grown by 2 px (frame px)
    Rect fine_highlight_{};  // the same in fine_'s coordinates
    float iris_ref_ = 0.0F;
    float sclera_ref_ = 0.0F;  // the bright level of clearly open frames (0: none yet)
    bool learned_ = false;  // iris_ref_ comes from a confident fit
    Vec2 held_{};
    bool have_held_ = false;
    Rect last_window_{};  // the last measure()'s window, clipped
};

}  // namespace facebox
