// Eye measurement (see eyes.hpp).
//
// Why hand-written and not OpenCV's threshold / findContours / fitEllipse: those allocate per
// call (contours are std::vectors), which the hot path may not, and a generic contour does not
// know which of its points are limbus and which are lid; here the lid's points are dropped
// before the fit, which is what keeps a half-covered iris from pulling the centre down. The
// whole measurement is a few passes over a ~120x64 window (the histogram and the coarse search
// on a 3x3-subsampled copy, the fine work in a box of about three iris radii). The column runs,
// the one hot loop, are vectorised by the compiler (pipeline/eye_runs.hpp, with their scalar
// reference).
//
// Why percentiles of the window's own luma and not fixed thresholds: exposure, skin tone and
// the helmet light differ per actor and per take, and the window follows the face, so its own
// statistics (a window is mostly skin, with some sclera and a little iris) are what stays
// comparable from frame to frame.
#include "pipeline/eyes.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace facebox {
namespace {

float clamp01(float v) {
    return std::clamp(v, 0.0F, 1.0F);
}

// Where the luma crosses t between a pixel at index i (value a) and i + 1 (value b).
float crossing(int i, float a, float b, float t) {
    const float d = a - b;
    if (d == 0.0F) return static_cast<float>(i) + 0.5F;
    return static_cast<float>(i) + clamp01((a - t) / d);
}

int lumaStep(const FrameView& f) {
    return f.format == PixelFormat::Yuyv ? 2 : 1;
}

// n luma bytes from src (every Step-th byte: 2 in YUYV) into dst; returns the largest. The
// stride a constant, so the compiler vectorises the copy and the maximum.
template <int Step>
int copyLuma(const std::uint8_t* __restrict src, std::uint8_t* __restrict dst, int n) {
    std::uint8_t m = 0;
    for (int x = 0; x < n; ++x) {
        const std::uint8_t v = src[x * Step];
        dst[x] = v;
        m = std::max(m, v);
    }
    return m;
}

}  // namespace

EyeMeasurer::EyeMeasurer(const EyeMeasurerOptions& options)
    : options_(options), column_state_(std::max(options.max_width, 8)) {
    options_.max_width = std::max(options_.max_width, 8);
    options_.max_height = std::max(options_.max_height, 8);
    const auto w = static_cast<std::size_t>(options_.max_width);
    const auto h = static_cast<std::size_t>(options_.max_height);
    coarse_.resize(w * h);
    fine_.resize(w * h);
    runs_.resize(std::max(w, h));
    points_.resize(2 * (w + h));
    profile_.resize(h);
    class_.resize(h);
    iris_ref_ = 0.0F;
    sclera_ref_ = 0.0F;
    learned_ = false;
}

void EyeMeasurer::reset() {
    iris_ref_ = 0.0F;
    learned_ = false;
    have_held_ = false;
    held_ = {};
    last_window_ = {};
}

EyeMeasurer::Levels EyeMeasurer::levels(int count) const {
    const auto percentile = [&](float q) {
        const auto want = static_cast<std::uint32_t>(q * static_cast<float>(count));
        std::uint32_t sum = 0;
        for (int v = 0; v < 256; ++v) {
            sum += hist_[v];
            if (sum > want) return static_cast<float>(v);
        }
        return 255.0F;
    };
    Levels lv;
    // The dark level: the 2nd percentile (iris, pupil, lashes), but the iris may be only 1 % of
    // a generous window, so never more than 25 above the darkest half per cent (the pupil).
    // The sclera may be only 5 %: the bright level is the 98th percentile.
    lv.dark = std::min(percentile(0.02F), percentile(0.005F) + 25.0F);
    lv.skin = percentile(0.50F);
    lv.bright = percentile(0.98F);
    // At least 20 levels under the skin: a closed eye's window may hold too few dark pixels for
    // its 2nd percentile to be one, and skin noise must not read as dark.
    lv.t_dark = std::min(lv.dark + 0.5F * (lv.skin - lv.dark), lv.skin - 20.0F);
    // Never within 12 levels of the skin: with the eye (nearly) closed there is no sclera, and
    // the lid's lighter patches must still read as skin.
    lv.t_sclera = std::max(lv.skin + 0.5F * (lv.bright - lv.skin), lv.skin + 12.0F);
    // A closed eye has no sclera, so its window's bright level is the lit lid skin's: with
    // the sclera's level learnt from clearly open frames, what is far below it is not sclera
    // (a bright lid would otherwise read as white of the eye, the lids as apart).
    if (sclera_ref_ > 0.0F) {
        lv.t_sclera = std::max(lv.t_sclera, lv.skin + 0.5F * (sclera_ref_ - lv.skin));
    }
    lv.t_spec = std::max(lv.bright + 0.5F * (255.0F - lv.bright), lv.bright + 20.0F);
    return lv;
}

// The iris among the window's dark runs: columns whose longest dark runs overlap their
// neighbours', scored by the sum of squared run lengths (a disc's columns are long, the lash
// line's short), divided by how much wider than an iris the group is (a brow is long too, but
// far wider than it is tall).
EyeMeasurer::Blob EyeMeasurer::findBlob(const std::uint8_t* buf, int w, int h, const Levels& lv,
                                        float min_run, float unit) {
    const float iris = iris_ref_ / unit;  // expected radius in this buffer's pixels
    const int gap = std::max(2, static_cast<int>(0.4F * iris));
    columnDarkRuns(buf, w, h, lv.t_dark, lv.t_spec, gap, column_state_, runs_.data());
    Blob best;
    float best_score = 0.0F;
    const float iris_width = std::max(2.0F, 2.5F * iris);
    int c0 = -1;
    float score = 0.0F;
    const auto finish = [&](int last) {
        if (c0 < 0) return;
        const float width = static_cast<float>(last - c0 + 1);
        const float over = std::max(1.0F, width / iris_width);
        const float s = score / (over * over);
        if (s > best_score) {
            best_score = s;
            best.c0 = c0;
            best.c1 = last;
        }
        c0 = -1;
        score = 0.0F;
    };
    for (int c = 0; c < w; ++c) {
        const DarkRun& r = runs_[c];
        const bool ok = r.valid() && r.length() >= min_run;
        if (ok && c0 >= 0) {
            const DarkRun& p = runs_[c - 1];
            if (r.first > p.last + 1 || r.last < p.first - 1) finish(c - 1);
        }
        if (!ok) {
            finish(c - 1);
            continue;
        }
        if (c0 < 0) c0 = c;
        score += r.length() * r.length();
    }
    finish(w - 1);
    if (best.c1 < best.c0) return best;
    double sw = 0.0, sx = 0.0, sy = 0.0;
    for (int c = best.c0; c <= best.c1; ++c) {
        const DarkRun& r = runs_[c];
        const double len = r.length();
        sw += len;
        sx += len * c;
        sy += len * 0.5 * (r.lo + r.hi);
        best.max_len = std::max(best.max_len, r.length());
    }
    best.cx = static_cast<float>(sx / sw);
    best.cy = static_cast<float>(sy / sw);
    return best;
}

// Least-squares conic A x^2 + B xy + C y^2 + D x + E y + F = 0 with A + C = 1 (linear in A, B,
// D, E, F; the xy term because an iris seen obliquely on a diagonal is a tilted ellipse) through
// points_[0, count), relative to `origin`; then the points further than a pixel or a tenth of
// the radius from it are dropped and it is fitted again. It must be an ellipse. Eigen's
// fixed-size 5x5 solve allocates nothing.
bool EyeMeasurer::fitEllipse(int count, Vec2 origin, Vec2& centre, float& ax, float& by) {
    for (int pass = 0; pass < 2; ++pass) {
        if (count < 8) return false;
        using Mat5 = Eigen::Matrix<double, 5, 5>;
        using Vec5 = Eigen::Matrix<double, 5, 1>;
        Mat5 m = Mat5::Zero();
        Vec5 v = Vec5::Zero();
        for (int i = 0; i < count; ++i) {
            const double x = points_[i].x - origin.x;
            const double y = points_[i].y - origin.y;
            Vec5 phi;
            phi << x * x - y * y, x * y, x, y, 1.0;
            m.noalias() += phi * phi.transpose();
            v += phi * (-y * y);
        }
        const Vec5 s = m.ldlt().solve(v);
        const double a = s[0];
        const double b = s[1];
        const double c = 1.0 - a;
        const double det = 4.0 * a * c - b * b;
        if (!(a > 0.05 && c > 0.05 && det > 0.01)) return false;
        // Centre: where the gradient vanishes; then the value there gives the size.
        const double x0 = (b * s[3] - 2.0 * c * s[2]) / det;
        const double y0 = (b * s[2] - 2.0 * a * s[3]) / det;
        const double k = -(a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + s[2] * x0 + s[3] * y0 + s[4]);
        if (!(k > 0.0)) return false;
        centre = {origin.x + static_cast<float>(x0), origin.y + static_cast<float>(y0)};
        // Horizontal and vertical half extents of the ellipse.
        ax = static_cast<float>(std::sqrt(4.0 * c * k / det));
        by = static_cast<float>(std::sqrt(4.0 * a * k / det));
        if (pass == 1) break;
        // Distance of each point to the ellipse, to first order: |Q| / |grad Q|.
        const double limit = std::max(1.0, 0.1 * std::min(ax, by));
        int kept = 0;
        for (int i = 0; i < count; ++i) {
            const double x = points_[i].x - origin.x;
            const double y = points_[i].y - origin.y;
            const double q = a * x * x + b * x * y + c * y * y + s[2] * x + s[3] * y + s[4];
            const double gx = 2.0 * a * x + b * y + s[2];
            const double gy = 2.0 * c * y + b * x + s[3];
            const double g = std::sqrt(gx * gx + gy * gy);
            if (g > 0.0 && std::abs(q) / g <= limit) points_[kept++] = points_[i];
        }
        if (kept == count) break;
        count = kept;
    }
    return true;
}

// The lids in the pupil's column: walk up and down from the pupil through anything that is not
// skin (iris, sclera, highlight, lashes; one skin-looking pixel, such as sclera in the lid's
// shadow, does not stop the walk) and take the crossing into skin.
void EyeMeasurer::measureLids(const FrameView& frame, Rect window, Vec2 pupil, const Levels& lv,
                              EyeObservation& out) {
    const int step = lumaStep(frame);
    const int h = window.height();
    const int xp = std::clamp(static_cast<int>(std::lround(pupil.x)), window.x0 + 1, window.x1 - 2);
    for (int r = 0; r < h; ++r) {
        const std::uint8_t* row =
            frame.plane[0] + static_cast<std::ptrdiff_t>(window.y0 + r) * frame.stride[0];
        profile_[r] =
            (static_cast<float>(row[(xp - 1) * step]) + row[xp * step] + row[(xp + 1) * step]) /
            3.0F;
    }
    // Classes: 0 skin, 1 dark (iris, pupil, lashes), 2 bright (sclera, highlight). A short
    // stretch of anything between two dark pixels is dark: the highlight inside the pupil
    // and its blended rim (mid-grey, like skin), whatever its brightness.
    for (int r = 0; r < h; ++r) {
        const float v = profile_[r];
        class_[r] = v < lv.t_dark ? 1 : (v > lv.t_sclera ? 2 : 0);
    }
    const int fill = std::max(2, static_cast<int>(0.5F * iris_ref_));
    for (int r = 0, last_dark = -1; r < h; ++r) {
        if (class_[r] != 1) continue;
        if (last_dark >= 0 && r - last_dark - 1 <= fill) {
            for (int k = last_dark + 1; k < r; ++k) class_[k] = 1;
        }
        last_dark = r;
    }
    // The highlight's box as well, for a highlight on the iris's edge.
    const bool through_highlight = xp + 1 >= highlight_.x0 && xp - 1 < highlight_.x1;
    const auto skin = [&](int r) {
        if (through_highlight && r + window.y0 >= highlight_.y0 && r + window.y0 < highlight_.y1)
            return false;
        return class_[r] == 0;
    };
    const auto threshold = [&](int r) { return profile_[r] < lv.t_dark ? lv.t_dark : lv.t_sclera; };
    int start = std::clamp(static_cast<int>(std::lround(pupil.y)) - window.y0, 0, h - 1);
    if (skin(start)) {
        // A closed eye's lash line sits up to about an iris radius from where the pupil was
        // held (looking up or down before the blink): search that far, and a little more.
        const int reach = std::max(2, static_cast<int>(1.5F * iris_ref_));
        int found = -1;
        for (int d = 1; d <= reach && found < 0; ++d) {
            if (start - d >= 0 && !skin(start - d))
                found = start - d;
            else if (start + d < h && !skin(start + d))
                found = start + d;
        }
        if (found < 0) {
            out.upper_lid = out.lower_lid = pupil.y;
            out.aperture = 0.0F;
            return;
        }
        start = found;
    }
    // One skin-looking pixel may be a sclera pixel in the lid's shadow or the blend of an edge;
    // two may be the blend from sclera into the lashes, when a lash pixel follows.
    const auto dark = [&](int r) { return class_[r] == 1; };
    const auto next = [&](int r, int dir) {
        if (r + dir >= 0 && r + dir < h && !skin(r + dir)) return r + dir;
        if (r + 2 * dir >= 0 && r + 2 * dir < h && !skin(r + 2 * dir)) return r + 2 * dir;
        if (r + 3 * dir >= 0 && r + 3 * dir < h && dark(r + 3 * dir)) return r + 3 * dir;
        return r;
    };
    int top = start;
    for (int r = next(top, -1); r != top; r = next(top, -1)) top = r;
    int bottom = start;
    for (int r = next(bottom, 1); r != bottom; r = next(bottom, 1)) bottom = r;
    const float y0 = static_cast<float>(window.y0);
    out.upper_lid = top > 0
                        ? y0 + crossing(top - 1, profile_[top - 1], profile_[top], threshold(top))
                        : y0 - 0.5F;
    out.lower_lid = bottom + 1 < h ? y0 + crossing(bottom, profile_[bottom], profile_[bottom + 1],
                                                   threshold(bottom))
                                   : y0 + static_cast<float>(h) - 0.5F;
    out.aperture = std::max(0.0F, out.lower_lid - out.upper_lid);
}

Rect EyeMeasurer::clip(const FrameView& frame, Rect window) const {
    window.x0 = std::max(window.x0, 0);
    window.y0 = std::max(window.y0, 0);
    window.x1 = std::min(window.x1, frame.width);
    window.y1 = std::min(window.y1, frame.height);
    // A window larger than the buffers: its centre part.
    if (window.width() > options_.max_width) {
        window.x0 += (window.width() - options_.max_width) / 2;
        window.x1 = window.x0 + options_.max_width;
    }
    if (window.height() > options_.max_height) {
        window.y0 += (window.height() - options_.max_height) / 2;
        window.y1 = window.y0 + options_.max_height;
    }
    return window;
}

// Every sub-th pixel of every sub-th row into coarse_ (cw x ch), and their histogram.
EyeMeasurer::Levels EyeMeasurer::coarsePass(const FrameView& frame, Rect window, int sub, int cw,
                                            int ch) {
    const int step = lumaStep(frame);
    std::fill(std::begin(hist_), std::end(hist_), 0U);
    for (int r = 0; r < ch; ++r) {
        const std::uint8_t* row =
            frame.plane[0] + static_cast<std::ptrdiff_t>(window.y0 + r * sub) * frame.stride[0];
        std::uint8_t* dst = &coarse_[static_cast<std::size_t>(r) * cw];
        for (int c = 0; c < cw; ++c) {
            const std::uint8_t v = row[(window.x0 + c * sub) * step];
            dst[c] = v;
            ++hist_[v];
        }
    }
    return levels(cw * ch);
}

// The full-resolution box around (cx, cy) into fine_, and the highlight's box in it, grown by
// 2 px (fine_highlight_; empty if none): a run that ends on the highlight (it sat on the run's
// end, so it did not bridge it) ends on something bright that is not sclera.
Rect EyeMeasurer::finePass(const FrameView& frame, Rect window, Vec2 c, const Levels& lv) {
    const float half = 1.5F * iris_ref_ + 3.0F;
    const Rect roi{std::max(window.x0, static_cast<int>(std::floor(c.x - half))),
                   std::max(window.y0, static_cast<int>(std::floor(c.y - half))),
                   std::min(window.x1, static_cast<int>(std::ceil(c.x + half)) + 1),
                   std::min(window.y1, static_cast<int>(std::ceil(c.y + half)) + 1)};
    const int step = lumaStep(frame);
    const int fw = roi.width();
    const int spec_above = static_cast<int>(std::floor(lv.t_spec));
    Rect h{fw, roi.height(), -1, -1};  // inclusive bounds while collecting
    for (int r = 0; r < roi.height(); ++r) {
        const std::uint8_t* row =
            frame.plane[0] + static_cast<std::ptrdiff_t>(roi.y0 + r) * frame.stride[0];
        std::uint8_t* dst = &fine_[static_cast<std::size_t>(r) * fw];
        const std::uint8_t* src = row + static_cast<std::ptrdiff_t>(roi.x0) * step;
        const int row_max = step == 2 ? copyLuma<2>(src, dst, fw) : copyLuma<1>(src, dst, fw);
        if (row_max <= spec_above) continue;
        for (int x = 0; x < fw; ++x) {
            if (dst[x] > spec_above) {
                h.x0 = std::min(h.x0, x - 2);
                h.x1 = std::max(h.x1, x + 2);
            }
        }
        h.y0 = std::min(h.y0, r - 2);
        h.y1 = std::max(h.y1, r + 2);
    }
    fine_highlight_ = h.x1 >= h.x0 ? Rect{h.x0, h.y0, h.x1 + 1, h.y1 + 1} : Rect{};
    highlight_ = fine_highlight_.empty()
                     ? Rect{}
                     : Rect{roi.x0 + fine_highlight_.x0, roi.y0 + fine_highlight_.y0,
                            roi.x0 + fine_highlight_.x1, roi.y0 + fine_highlight_.y1};
    return roi;
}

// The iris's boundary points that border sclera (the limbus) into points_: the ends of the
// long column runs of the blob, and the ends of each row's run through the blob's centre
// column. Returns how many.
int EyeMeasurer::limbusPoints(const Blob& blob, int fw, int fh, const Levels& lv) {
    const auto at = [&](int r, int c) { return fine_[static_cast<std::size_t>(r) * fw + c]; };
    const Rect& hl = fine_highlight_;
    const auto sclera = [&](int r, int c) {
        return static_cast<float>(at(r, c)) > lv.t_sclera &&
               !(c >= hl.x0 && c < hl.x1 && r >= hl.y0 && r < hl.y1);
    };
    int n = 0;
    // Column ends: only columns with a long run (the lash line's ends border sclera too).
    for (int c = blob.c0; c <= blob.c1; ++c) {
        const DarkRun& r = runs_[c];
        if (r.length() < 0.35F * blob.max_len) continue;
        if (r.first >= 2 && sclera(r.first - 2, c)) points_[n++] = {static_cast<float>(c), r.lo};
        if (r.last + 2 < fh && sclera(r.last + 2, c)) points_[n++] = {static_cast<float>(c), r.hi};
    }
    // Row ends; a highlight inside the row's run (up to `gap` pixels) does not end it.
    const int gap = std::max(2, static_cast<int>(0.4F * iris_ref_));
    const int mid = std::clamp(static_cast<int>(std::lround(blob.cx)), 0, fw - 1);
    for (int r = 0; r < fh; ++r) {
        const std::uint8_t* row = &fine_[static_cast<std::size_t>(r) * fw];
        if (row[mid] >= lv.t_dark) continue;
        int left = mid;
        for (int c = mid - 1; c >= 0; --c) {
            if (row[c] < lv.t_dark) {
                left = c;
            } else if (!(row[c] > lv.t_spec && left - c <= gap)) {
                break;
            }
        }
        int right = mid;
        for (int c = mid + 1; c < fw; ++c) {
            if (row[c] < lv.t_dark) {
                right = c;
            } else if (!(row[c] > lv.t_spec && c - right <= gap)) {
                break;
            }
        }
        if (left >= 2 && sclera(r, left - 2)) {
            points_[n++] = {crossing(left - 1, row[left - 1], row[left], lv.t_dark),
                            static_cast<float>(r)};
        }
        if (right + 2 < fw && sclera(r, right + 2)) {
            points_[n++] = {crossing(right, row[right], row[right + 1], lv.t_dark),
                            static_cast<float>(r)};
        }
    }
    return n;
}

int EyeMeasurer::subsampling() const {
    return iris_ref_ >= 9.0F ? 3 : (iris_ref_ >= 6.0F ? 2 : 1);
}

void EyeMeasurer::rowsToRead(WarmRows& rows) const {
    // Every row of the last window: the coarse pass reads every sub-th row of the window, whose
    // phase changes when the window moves by a pixel, and the fine box and the lids' columns lie
    // inside it. Measured on the rig clip, reading all its rows costs no more than reading only
    // those (docs/PERFORMANCE.md); aligning the coarse grid to the frame instead (session 10)
    // cost the rig's gaze 0.55 -> 0.79 deg RMS yaw.
    const Rect& w = last_window_;
    if (w.width() < 8 || w.height() < 8) return;
    rows.add(w, 1);
}

EyeObservation EyeMeasurer::measure(const FrameView& frame, Rect window) {
    const EyeObservation out = measureIn(frame, window);
    last_window_ = clip(frame, window);
    return out;
}

EyeObservation EyeMeasurer::measureIn(const FrameView& frame, Rect window) {
    EyeObservation out;
    highlight_ = Rect{};
    window = clip(frame, window);
    out.pupil = have_held_ ? held_
                           : Vec2{0.5F * static_cast<float>(window.x0 + window.x1 - 1),
                                  0.5F * static_cast<float>(window.y0 + window.y1 - 1)};
    if (window.width() < 8 || window.height() < 8 || frame.plane[0] == nullptr) return out;
    if (iris_ref_ <= 0.0F) iris_ref_ = 0.1F * static_cast<float>(window.width());

    // 1. Levels, from a subsampled copy (the iris is still several subsampled pixels wide:
    // every third pixel of every third row for irises of 9 px radius and more).
    const int sub = subsampling();
    const int cw = (window.width() + sub - 1) / sub;
    const int ch = (window.height() + sub - 1) / sub;
    const Levels lv = coarsePass(frame, window, sub, cw, ch);

    // 2. Coarse iris.
    const Blob coarse = findBlob(coarse_.data(), cw, ch, lv, 1.5F, static_cast<float>(sub));
    float confidence = clamp01((lv.skin - lv.dark - 15.0F) / 25.0F);
    if (coarse.c1 < coarse.c0 || confidence <= 0.0F) {
        measureLids(frame, window, out.pupil, lv, out);
        return out;
    }
    if (!learned_) {
        // Until a confident fit has taught it, the expected radius comes from the coarse iris
        // itself when that looks like a disc (about as tall as wide, unlike the lash line): the
        // prior from the window's size is only a guess.
        const float wide_px = static_cast<float>((coarse.c1 - coarse.c0 + 1) * sub);
        const float tall_px = coarse.max_len * static_cast<float>(sub);
        if (tall_px >= 0.6F * wide_px && tall_px <= 1.6F * wide_px) {
            iris_ref_ = std::max(2.0F, 0.5F * wide_px);
        }
    }

    // 3. Full resolution around it: the limbus and the ellipse through it.
    const Vec2 at{static_cast<float>(window.x0) + coarse.cx * static_cast<float>(sub),
                  static_cast<float>(window.y0) + coarse.cy * static_cast<float>(sub)};
    const Rect roi = finePass(frame, window, at, lv);
    const int fw = roi.width();
    const int fh = roi.height();
    const Blob blob = findBlob(fine_.data(), fw, fh, lv, 2.0F, 1.0F);
    if (blob.c1 < blob.c0) {
        measureLids(frame, window, out.pupil, lv, out);
        return out;
    }
    const int n = limbusPoints(blob, fw, fh, lv);
    Vec2 centre{blob.cx, blob.cy};
    float ax = 0.5F * static_cast<float>(blob.c1 - blob.c0 + 1);
    float by = ax;
    bool fitted = fitEllipse(n, centre, centre, ax, by);
    if (fitted) {
        const bool plausible = ax > 0.5F * iris_ref_ && ax < 1.8F * iris_ref_ &&
                               by > 0.4F * iris_ref_ && by < 1.8F * iris_ref_ && centre.x > -1.0F &&
                               centre.x < static_cast<float>(fw) && centre.y > -1.0F - iris_ref_ &&
                               centre.y < static_cast<float>(fh) + iris_ref_;
        if (!plausible) {
            fitted = false;
            centre = {blob.cx, blob.cy};
            ax = by = 0.5F * static_cast<float>(blob.c1 - blob.c0 + 1);
        }
    }
    const Vec2 pupil{static_cast<float>(roi.x0) + centre.x, static_cast<float>(roi.y0) + centre.y};

    // 5. Confidence: contrast, visible iris height in its centre column, the group's width,
    // the fit.
    const int cc = std::clamp(static_cast<int>(std::lround(centre.x)), blob.c0, blob.c1);
    const float visible = runs_[cc].length() / (2.0F * iris_ref_);
    const float width = static_cast<float>(blob.c1 - blob.c0 + 1) / (2.0F * iris_ref_);
    confidence *= clamp01((visible - 0.15F) / 0.25F);
    confidence *= clamp01((width - 0.3F) / 0.2F) * clamp01((2.2F - width) / 0.5F);
    confidence *= fitted ? 1.0F : 0.6F;
    out.confidence = confidence;
    if (confidence >= kHoldConfidence) {
        out.pupil = pupil;
        out.found = true;
        out.iris_radius = ax;
        // Held only from a clear view: the frames of a closing lid (found, but with the iris
        // mostly covered) are the least accurate.
        if (confidence >= kKeepConfidence) {
            held_ = pupil;
            have_held_ = true;
        }
        if (fitted && confidence > 0.8F) {
            const float r = std::max(ax, by);  // the other one is foreshortened by the gaze
            iris_ref_ = learned_ ? iris_ref_ + 0.05F * (r - iris_ref_) : r;
            learned_ = true;
            // The sclera's level, followed slowly (a brightness drift) from open eyes only.
            sclera_ref_ = sclera_ref_ > 0.0F ? sclera_ref_ + 0.05F * (lv.bright - sclera_ref_)
                                             : lv.bright;
        }
    }
    // 4. Lids, in the reported pupil's column.
    measureLids(frame, window, out.pupil, lv, out);
    return out;
}

}  // namespace facebox
