// The per-frame pipeline: tracking -> eyes -> smoothing -> solve (see pipeline.hpp).
#include "pipeline/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace facebox {
namespace {

std::vector<Vec2> nominalPositions(const Layout& layout) {
    std::vector<Vec2> p;
    p.reserve(layout.markers.size());
    for (const MarkerDef& m : layout.markers) p.push_back(m.at);
    return p;
}

std::int64_t nowNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// The model's offsets (updateResiduals): kept up to this fraction of the marker's window (a
// larger one is a dot the marker should not be on, or a model pulled off by one), and shrunk
// by kResidualDecay a frame while the marker is lost (the face moves on; the offset with it).
constexpr float kResidualCap = 0.25F;
constexpr float kResidualDecay = 0.8F;

}  // namespace

Pipeline::Pipeline(const Layout& layout, const PipelineParams& params, Lens* lens)
    : layout_(layout),
      params_(params),
      tracker_(layout_, params.tracking),
      lens_(lens),
      smoother_(params.smoothing, layout.markers.size()),
      positions_(layout.markers.size()),
      predicted_(layout.markers.size()),
      scratch_(layout.markers.size()),
      residual_(layout.markers.size()),
      corrected_(layout.markers.size()),
      trusted_(layout.markers.size()),
      rigid_use_(layout.markers.size()),
      stabilised_(layout.markers.size()),
      eye_solver_(layout_, params.eyes),
      last_eyes_(layout.eyes.size()) {
    for (const MarkerDef& m : layout_.markers) has_rigid_ = has_rigid_ || m.rigid;
    eye_measurers_.reserve(layout_.eyes.size());
    for (const EyeDef& e : layout_.eyes) {
        // A window larger than the measurer's default maximum is measured whole.
        EyeMeasurerOptions o;
        o.max_width = std::max(o.max_width, e.window_w);
        o.max_height = std::max(o.max_height, e.window_h);
        eye_measurers_.emplace_back(o);
    }
    if (lens_ != nullptr) lens_->reserve(layout_.markers.size());
}

FrameResult makeFrameResult(const Layout& layout) {
    FrameResult r;
    r.markers.resize(layout.markers.size());
    r.undistorted.resize(layout.markers.size());
    r.smoothed.resize(layout.markers.size());
    r.weights.assign(layout.blendshapes.size(), 0.0F);
    r.residuals.assign(layout.regions.size(), 0.0F);
    r.eyes.resize(layout.eyes.size());
    r.eye_weights.assign(layout.eyes.size() * kEyeChannelsPerEye, 0.0F);
    r.eye_angles.assign(layout.eyes.size() * kEyeAnglesPerEye, 0.0F);
    return r;
}

std::vector<std::string> outputChannelNames(const Layout& layout) {
    std::vector<std::string> names;
    for (const BlendshapeDef& b : layout.blendshapes) names.push_back(b.name);
    for (const EyeDef& e : layout.eyes) {
        for (int c = 0; c < kEyeChannelsPerEye; ++c) names.push_back(eyeChannelName(e.side, c));
    }
    return names;
}

FrameResult Pipeline::makeResult() const { return makeFrameResult(layout_); }

void Pipeline::setProfile(std::shared_ptr<const Profile> profile, bool reseed) {
    profile_ = std::move(profile);
    solver_.reset();
    if (profile_) solver_.emplace(layout_, params_.solver, *profile_);
    std::fill(residual_.begin(), residual_.end(), Vec2{});  // offsets from the old model
    eye_solver_.setProfile(profile_ ? std::span<const EyeProfile>(profile_->eyes)
                                    : std::span<const EyeProfile>());
    if (reseed) reset();
}

void Pipeline::reset() {
    if (profile_ && lens_ != nullptr) {
        // The profile's rest pose is undistorted; the tracker starts where the dots are in
        // the picture.
        std::vector<Vec2> start(profile_->rest.size());
        lens_->distort(profile_->rest, start);
        tracker_.reset(start);
    } else {
        tracker_.reset(profile_ ? std::span<const Vec2>(profile_->rest)
                                : std::span<const Vec2>(nominalPositions(layout_)));
    }
    smoother_.reset();
    last_slip_ = Similarity{};
    std::fill(residual_.begin(), residual_.end(), Vec2{});
    for (EyeMeasurer& m : eye_measurers_) m.reset();
    std::fill(last_eyes_.begin(), last_eyes_.end(), EyeObservation{});
    eye_solver_.reset();
}

void Pipeline::updateResiduals(std::span<const Vec2> model,
                               std::span<const MarkerObservation> markers) {
    for (std::size_t i = 0; i < markers.size(); ++i) {
        const MarkerDef& m = layout_.markers[i];
        const Vec2 r = markers[i].pos - model[i];
        if (markers[i].lost) {
            residual_[i] = kResidualDecay * residual_[i];
        } else if (std::abs(r.x) <= kResidualCap * static_cast<float>(m.window_w) &&
                   std::abs(r.y) <= kResidualCap * static_cast<float>(m.window_h)) {
            residual_[i] = r;
        } else {
            residual_[i] = Vec2{};  // on another dot, or the model was pulled: no offset
        }
    }
}

void Pipeline::toProfileSpace() {
    if (lens_ == nullptr) return;
    lens_->undistort(positions_, scratch_);
    std::copy(scratch_.begin(), scratch_.end(), positions_.begin());
}

void Pipeline::measureEyes(const FrameView& frame, FrameResult& out) {
    // The rows the eyes will read (where they read last frame), read once first: ~750 cache
    // lines of a frame fresh from the camera, with all their misses in flight together
    // (docs/PERFORMANCE.md: the eyes took half as long again without it).
    eye_rows_.clear();
    for (const EyeMeasurer& m : eye_measurers_) m.rowsToRead(eye_rows_);
    warm_sum_ += eye_rows_.warm(frame);
    for (std::size_t e = 0; e < layout_.eyes.size(); ++e) {
        const EyeDef& def = layout_.eyes[e];
        // The anchors' nominal mean moved by the tracked anchors' mean displacement: with all
        // of them tracked that is their tracked mean; a lost one (held where it was lost) is
        // left out without pulling the window toward where the others sit.
        Vec2 nominal{}, moved{};
        int tracked = 0;
        for (const int a : def.anchors) {
            const MarkerDef& m = layout_.markers[static_cast<std::size_t>(a)];
            nominal = nominal + m.at;
            const MarkerObservation& o = out.markers[static_cast<std::size_t>(a)];
            if (o.lost) continue;
            moved = moved + (o.pos - m.at);
            ++tracked;
        }
        EyeObservation& obs = out.eyes[e];
        Rect window{};
        if (tracked > 0) {
            const float n = static_cast<float>(def.anchors.size());
            const float t = static_cast<float>(tracked);
            const Vec2 centre =
                Vec2{nominal.x / n + moved.x / t, nominal.y / n + moved.y / t} + def.offset;
            window = centredWindow(centre, def.window_w, def.window_h, frame.width, frame.height);
        }
        if (window.empty()) {
            // Nowhere to look (no anchor tracked, or the window left the frame): the last
            // measurement, held, reported as not seen.
            obs = last_eyes_[e];
            obs.found = false;
            obs.confidence = 0.0F;
            obs.iris_radius = 0.0F;
            continue;
        }
        obs = eye_measurers_[e].measure(frame, window);
        last_eyes_[e] = obs;
    }
}

void Pipeline::process(const FrameView& frame, FrameResult& out) {
    out.frame = frame.sequence;
    out.timestamp_ns = frame.timestamp_ns;
    const std::int64_t t0 = nowNs();
    // Track, then with a profile predict every marker from the markers that held (the
    // calibrated model) and let the lost ones, and those the model says were mis-predicted,
    // search there; without one, recovery follows each marker's tracked neighbours.
    tracker_.follow(frame, out.markers);
    if (solver_) {
        for (std::size_t i = 0; i < out.markers.size(); ++i) {
            positions_[i] = out.markers[i].pos;
            trusted_[i] = out.markers[i];
            trusted_[i].lost = !tracker_.trusted(i, out.markers[i]) || tracker_.contested(i);
        }
        toProfileSpace();
        // The model knows the face without the helmet's slip: predicted from the positions
        // with last frame's slip removed, and put back where the slipped camera sees them.
        if (has_rigid_) {
            for (Vec2& p : positions_) p = last_slip_.undo(p);
        }
        solver_->predict(positions_, trusted_, predicted_);
        // A trusted marker the model puts half a window or more from where it was found is
        // on another dot (or the model is being pulled by one that is): solved again without.
        // (With a lens both are undistorted; the window is the picture's, a few per cent off.)
        bool outliers = false;
        for (std::size_t i = 0; i < out.markers.size(); ++i) {
            if (trusted_[i].lost) continue;
            const MarkerDef& m = layout_.markers[i];
            const Vec2 d = positions_[i] - predicted_[i];
            if (std::abs(d.x) > 0.5F * static_cast<float>(m.window_w) ||
                std::abs(d.y) > 0.5F * static_cast<float>(m.window_h)) {
                trusted_[i].lost = true;
                outliers = true;
            }
        }
        if (outliers) solver_->predict(positions_, trusted_, predicted_);
        if (has_rigid_) {
            for (Vec2& p : predicted_) p = last_slip_.apply(p);
        }
        // The model predicts in profile space; the search windows are in the picture.
        if (lens_ != nullptr) lens_->distort(predicted_, scratch_);
        const std::span<const Vec2> model = lens_ != nullptr ? scratch_ : predicted_;
        // Each search is centred on the model's prediction plus the marker's offset from it
        // when last seen: a linear model misses a lip's roll by a few px, and that miss is
        // much the same from one frame to the next (it is the face's nonlinearity, a smooth
        // function of the pose), so one dot two markers claim goes to its owner.
        for (std::size_t i = 0; i < model.size(); ++i) corrected_[i] = model[i] + residual_[i];
        tracker_.recover(frame, corrected_, out.markers);
        updateResiduals(model, out.markers);
    } else {
        tracker_.recover(frame, {}, out.markers);
    }
    const std::int64_t t1 = nowNs();
    measureEyes(frame, out);
    const std::int64_t te = nowNs();
    int lost = 0;
    for (std::size_t i = 0; i < out.markers.size(); ++i) {
        positions_[i] = out.markers[i].pos;
        lost += out.markers[i].lost ? 1 : 0;
    }
    out.lost = lost;
    toProfileSpace();
    for (std::size_t i = 0; i < out.markers.size(); ++i) {
        out.undistorted[i] = out.markers[i];
        out.undistorted[i].pos = positions_[i];
    }
    smoother_.apply(positions_, frame.timestamp_ns, out.smoothed);
    const std::int64_t t2 = nowNs();
    out.slip = Similarity{};
    if (solver_ && has_rigid_) {
        // The helmet's slip against the rest pose, from the rigid markers that are tracked;
        // every marker is solved as it would be without it.
        for (std::size_t i = 0; i < out.markers.size(); ++i) {
            rigid_use_[i] = layout_.markers[i].rigid && !out.markers[i].lost ? 1 : 0;
        }
        out.slip = estimateSimilarity(profile_->rest, out.smoothed, rigid_use_);
        for (std::size_t i = 0; i < out.smoothed.size(); ++i) {
            stabilised_[i] = out.slip.undo(out.smoothed[i]);
        }
        solver_->solve(stabilised_, out.markers, out.weights, out.residuals);
        out.solved = true;
        last_slip_ = out.slip;
    } else if (solver_) {
        solver_->solve(out.smoothed, out.markers, out.weights, out.residuals);
        out.solved = true;
    } else {
        std::fill(out.weights.begin(), out.weights.end(), 0.0F);
        std::fill(out.residuals.begin(), out.residuals.end(), 0.0F);
        out.solved = false;
    }
    const std::int64_t t3 = nowNs();
    // The eye channels, with the slip the solve found (the identity without rigid markers).
    eye_solver_.solve(out.eyes, out.slip, frame.timestamp_ns, out.eye_weights, out.eye_angles);
    const std::int64_t t4 = nowNs();
    out.track_ns = t1 - t0;
    out.eyes_ns = (te - t1) + (t4 - t3);
    out.smooth_ns = t2 - te;
    out.solve_ns = t3 - t2;
}

}  // namespace facebox
