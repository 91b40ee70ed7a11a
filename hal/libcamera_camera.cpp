// The libcamera camera (see libcamera_camera.hpp): open, configure, map, start, read. The
// pure decisions are in libcamera_logic.cpp, the manager and the stream in libcamera_stream.cpp.
#include "hal/libcamera_camera.hpp"

#include "hal/clock.hpp"
#include "hal/frame_source.hpp"  // bgrToYuyv
#include "hal/libcamera_stream.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <mutex>
#include <sstream>

namespace facebox {

using namespace libcam_detail;

// ---- the camera -----------------------------------------------------------------------------

LibcameraSettings libcameraSettings(const CameraConfig& config) {
    LibcameraSettings s;
    s.source = config.source;
    s.width = config.width;
    s.height = config.height;
    s.fps = config.fps;
    s.controls = config.controls;
    s.controls_line = config.controls_line;
    return s;
}

LibcameraCamera::LibcameraCamera(LibcameraSettings settings) : settings_(std::move(settings)) {
    info_.backend = "libcamera";
    info_.device = settings_.source;
    info_.requested_fps = settings_.fps;
    source_ = libcam::parseLibcameraSource(settings_.source, source_error_);
}

LibcameraCamera::~LibcameraCamera() {
    close();
}

CameraResult LibcameraCamera::open() {
    if (state_ != CameraState::Absent) return wrongState("open");
    CameraResult r = openSteps();
    if (!r) {
        close();  // releases whatever the steps got; the camera stays Absent
        error_ = r.error;
        return r;
    }
    state_ = CameraState::Opening;
    return r;
}

CameraResult LibcameraCamera::openSteps() {
    if (!source_) return CameraResult::failure(CameraErrorKind::NoDevice, source_error_);
    std::string error;
    manager_ = LibcameraManagerRef::acquire(error);
    if (!manager_) return CameraResult::failure(CameraErrorKind::Io, error);
    const std::vector<std::shared_ptr<lc::Camera>> cameras = manager_->get().cameras();
    std::vector<std::string> ids;
    for (const auto& c : cameras) ids.push_back(c->id());
    const auto index = libcam::findCamera(*source_, ids, settings_.source, error);
    if (!index) return CameraResult::failure(CameraErrorKind::NoDevice, error);
    camera_ = cameras[*index];
    info_.device = camera_->id();
    info_.card = cameraModel(*camera_);
    if (const int ret = camera_->acquire(); ret < 0) {
        const std::string why =
            ret == -EBUSY ? " is in use by another program" : ": " + errText(ret);
        return CameraResult::failure(errKind(ret), "libcamera camera " + info_.device + why);
    }
    acquired_ = true;
    if (auto r = configureStream(); !r) return r;
    if (auto r = allocateBuffers(); !r) return r;
    if (auto r = prepareControls(); !r) return r;
    info_.timestamps = "monotonic";
    info_.description = (info_.card.empty() ? std::string("camera") : info_.card) +
                        " (libcamera) " + info_.device + ", " + std::to_string(info_.width) + "x" +
                        std::to_string(info_.height) + " " + info_.pixel_format +
                        (converted_ ? " (converted to YUYV)" : "");
    return CameraResult::success();
}

CameraResult LibcameraCamera::configureStream() {
    const std::string& id = info_.device;
    for (const lc::StreamRole role : {lc::StreamRole::VideoRecording, lc::StreamRole::Viewfinder}) {
        config_ = camera_->generateConfiguration({role});
        if (config_ && !config_->empty()) break;
    }
    if (!config_ || config_->empty()) {
        return CameraResult::failure(CameraErrorKind::BadFormat,
                                     "libcamera camera " + id + " offers no video stream");
    }
    lc::StreamConfiguration& cfg = config_->at(0);
    const lc::StreamFormats formats = cfg.formats();  // a copy: validate() may touch cfg
    std::vector<std::string> offered;
    for (const lc::PixelFormat& pf : formats.pixelformats()) offered.push_back(pf.toString());
    const std::vector<std::string> candidates = libcam::preferredFormats(offered);
    if (candidates.empty()) {
        return CameraResult::failure(
            CameraErrorKind::BadFormat,
            "libcamera camera " + id +
                " offers no format facebox reads (YUYV, NV12, YUV420, YUV422, RGB888, BGR888), "
                "only " +
                join(offered));
    }
    const lc::Size want(static_cast<unsigned>(settings_.width),
                        static_cast<unsigned>(settings_.height));
    const unsigned int buffers =
        std::max(cfg.bufferCount, static_cast<unsigned int>(std::max(settings_.buffers, 1)));
    std::string tried;
    bool chosen = false;
    for (const std::string& name : candidates) {
        const lc::PixelFormat pf = lc::PixelFormat::fromString(name);
        cfg.pixelFormat = pf;
        cfg.size = want;
        cfg.bufferCount = buffers;
        const auto status = config_->validate();
        if (status != lc::CameraConfiguration::Invalid && cfg.pixelFormat == pf &&
            cfg.size == want) {
            chosen = true;
            break;
        }
        tried += (tried.empty() ? "" : "; ") + name + " " + want.toString() + " became " +
                 (status == lc::CameraConfiguration::Invalid
                      ? std::string("invalid")
                      : cfg.pixelFormat.toString() + " " + cfg.size.toString());
    }
    if (!chosen) {
        return CameraResult::failure(CameraErrorKind::BadFormat,
                                     "libcamera camera " + id + " cannot deliver " +
                                         want.toString() + " in a format facebox reads (" + tried +
                                         "); it offers " + join(describeFormats(formats)));
    }
    if (const int ret = camera_->configure(config_.get()); ret < 0) {
        return CameraResult::failure(errKind(ret),
                                     "libcamera camera " + id + ": configure: " + errText(ret));
    }
    info_.width = static_cast<int>(cfg.size.width);
    info_.height = static_cast<int>(cfg.size.height);
    info_.pixel_format = cfg.pixelFormat.toString();
    return CameraResult::success();
}

CameraResult LibcameraCamera::allocateBuffers() {
    const std::string& id = info_.device;
    const lc::StreamConfiguration& cfg = config_->at(0);
    lc::Stream* stream = cfg.stream();
    allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
    if (const int ret = allocator_->allocate(stream); ret <= 0) {
        return CameraResult::failure(errKind(ret),
                                     "libcamera camera " + id + ": buffer allocation: " +
                                         (ret == 0 ? std::string("no buffers") : errText(ret)));
    }
    try {
        events_.emplace();
    } catch (const Error& e) {
        return CameraResult::failure(CameraErrorKind::Io, e.what());
    }
    stream_ = std::make_shared<LibcameraStream>(events_->fd());
    const std::string name = cfg.pixelFormat.toString();
    const bool rgb = libcam::isRgbFormat(name);
    FrameView shape;
    shape.format = rgb ? PixelFormat::Yuyv : *libcam::pixelFormatFromName(name);
    shape.width = info_.width;
    shape.height = info_.height;
    // An RGB frame is one plane of stride x height: Yuyv's layout, whatever its bytes mean.
    const libcam::PlaneLayout layout =
        libcam::planeLayout(shape.format, shape.width, shape.height, static_cast<int>(cfg.stride));
    if (rgb) {
        if (info_.width % 2 != 0) {
            return CameraResult::failure(
                CameraErrorKind::BadFormat,
                "libcamera camera " + id + ": " + name + " needs an even width to become YUYV");
        }
        swap_rb_ = name == "BGR888";
        converted_ = std::make_shared<FrameSlots>(3);
        row_.resize(static_cast<std::size_t>(info_.width) * 3);
    }
    const auto& buffers = allocator_->buffers(stream);
    for (std::size_t i = 0; i < buffers.size(); ++i) {
        std::unique_ptr<lc::Request> request = camera_->createRequest(i);
        if (!request || request->addBuffer(stream, buffers[i].get()) < 0) {
            return CameraResult::failure(CameraErrorKind::Io,
                                         "libcamera camera " + id + ": cannot create a request");
        }
        std::string error;
        if (!stream_->addBuffer(std::move(request), *buffers[i], shape, layout, error)) {
            return CameraResult::failure(CameraErrorKind::BadFormat,
                                         "libcamera camera " + id + ": " + error);
        }
    }
    taken_.reserve(buffers.size());
    camera_->requestCompleted.connect(stream_.get(), &LibcameraStream::requestCompleted);
    manager_->watch(camera_.get(), stream_.get());
    return CameraResult::success();
}

CameraResult LibcameraCamera::prepareControls() {
    controls_ = std::make_unique<lc::ControlList>(lc::controls::controls);
    std::vector<std::pair<const lc::ControlId*, libcam::ControlDesc>> all;
    for (const auto& [id, info] : camera_->controls())
        all.emplace_back(id, describeControl(*id, info));
    std::sort(all.begin(), all.end(),
              [](const auto& a, const auto& b) { return a.second.name < b.second.name; });
    std::vector<libcam::ControlDesc> descs;
    info_.controls.clear();
    for (const auto& [id, d] : all) {
        descs.push_back(d);
        info_.controls.push_back(toCameraControl(d));
    }
    info_.applied.clear();
    const std::string where =
        "[camera.controls]" +
        (settings_.controls_line > 0 ? " line " + std::to_string(settings_.controls_line) : "") +
        ": libcamera camera " + info_.device + ": ";
    for (const auto& [name, value] : settings_.controls) {
        const libcam::ControlDesc* d = libcam::findControl(descs, name);
        if (d == nullptr) {
            return CameraResult::failure(
                CameraErrorKind::BadControl,
                libcam::unknownControlMessage(name, descs, info_.device, settings_.controls_line));
        }
        if (auto why = libcam::checkControlValue(*d, value)) {
            return CameraResult::failure(CameraErrorKind::BadControl, where + *why);
        }
        const lc::ControlId* id = all[static_cast<std::size_t>(d - descs.data())].first;
        controls_->set(id->id(), toControlValue(id->type(), value));
        info_.applied.emplace_back(d->name, value);
    }
    // The rate: FrameDurationLimits {d, d} where the camera has it. Otherwise the pipeline
    // runs at its own rate, known from the frames' FrameDuration or measured (0 until then).
    info_.fps = 0.0;
    limits_rate_ = false;
    const auto limits = camera_->controls().find(lc::controls::FrameDurationLimits.id());
    if (limits != camera_->controls().end()) {
        const auto lo = asDouble(limits->second.min()).value_or(0);
        const auto hi = asDouble(limits->second.max()).value_or(0);
        const std::int64_t d = libcam::frameDurationUs(settings_.fps, static_cast<std::int64_t>(lo),
                                                       static_cast<std::int64_t>(hi));
        if (d > 0) {
            controls_->set(lc::controls::FrameDurationLimits, {d, d});
            info_.fps = 1e6 / static_cast<double>(d);
            limits_rate_ = true;
        }
    }
    return CameraResult::success();
}

CameraResult LibcameraCamera::start() {
    if (state_ != CameraState::Opening) return wrongState("start");
    const std::string& id = info_.device;
    if (stream_->lost()) {
        return fail(CameraErrorKind::NoDevice, "libcamera camera " + id + " was removed");
    }
    if (const int ret = camera_->start(controls_.get()); ret < 0) {
        return fail(errKind(ret), "libcamera camera " + id + ": start: " + errText(ret));
    }
    started_ = true;
    last_sequence_.reset();
    rate_start_.reset();
    if (const int ret = stream_->begin(camera_.get(), *controls_); ret < 0) {
        stopStream();
        return fail(errKind(ret), "libcamera camera " + id + ": queueRequest: " + errText(ret));
    }
    state_ = CameraState::Streaming;
    return CameraResult::success();
}

void LibcameraCamera::stopStream() {
    if (!started_) return;
    stream_->end();   // first: nothing is requeued to a stopping camera
    camera_->stop();  // cancels what is queued, synchronously; a no-op once disconnected
    stream_->end();
    started_ = false;
}

void LibcameraCamera::stop() {
    if (state_ != CameraState::Streaming) return;
    stopStream();
    state_ = CameraState::Opening;
}

void LibcameraCamera::close() {
    stopStream();
    if (stream_) {
        if (camera_) camera_->requestCompleted.disconnect(stream_.get());
        if (manager_) manager_->unwatch(stream_.get());
        stream_->detach();  // drops the requests; FrameRefs still out keep the mappings
        stream_.reset();
    }
    allocator_.reset();  // frees the buffers (their memory lives on while mapped)
    config_.reset();
    controls_.reset();
    converted_.reset();  // FrameRefs still out keep their copies
    swap_rb_ = false;
    if (acquired_) camera_->release();
    acquired_ = false;
    camera_.reset();
    manager_.reset();  // the last user stops the CameraManager
    events_.reset();  // after detach(): the stream no longer signals it
    state_ = CameraState::Absent;
}

int LibcameraCamera::fd() const {
    return state_ == CameraState::Streaming && events_ ? events_->fd() : -1;
}

ReadResult LibcameraCamera::lose(CameraErrorKind kind, std::string message) {
    state_ = CameraState::Lost;
    error_ = CameraError{kind, std::move(message)};
    return ReadResult::Lost;
}

ReadResult LibcameraCamera::read(FrameRef& out) {
    if (state_ == CameraState::Lost) return ReadResult::Lost;
    if (state_ != CameraState::Streaming) return ReadResult::WouldBlock;
    if (stream_->take(taken_)) {
        return lose(CameraErrorKind::NoDevice,
                    "libcamera camera " + info_.device + " was removed (unplugged?)");
    }
    if (taken_.empty()) return ReadResult::WouldBlock;
    // Oldest first: sequence gaps are frames the pipeline dropped; all but the newest
    // completed request go straight back (latest wins).
    bool bad = false;
    std::uint32_t index = 0;
    for (std::size_t k = 0; k < taken_.size(); ++k) {
        index = taken_[k];
        const lc::Request* request = stream_->request(index);
        const lc::FrameMetadata& md = request->buffers().begin()->second->metadata();
        bad = request->status() != lc::Request::RequestComplete ||
              md.status != lc::FrameMetadata::FrameSuccess;
        if (!bad) {
            if (last_sequence_ && md.sequence > *last_sequence_ + 1) {
                counters_.dropped += md.sequence - *last_sequence_ - 1;
            }
            last_sequence_ = md.sequence;
        }
        if (k + 1 == taken_.size()) break;
        ++(bad ? counters_.bad_frames : counters_.dropped);
        stream_->requeue(index);
    }
    lc::Request* request = stream_->request(index);
    const lc::FrameMetadata& md = request->buffers().begin()->second->metadata();
    std::size_t used = 0;
    for (const auto& p : md.planes()) used += p.bytesused;
    if (bad || used == 0) {
        // Read everything before the requeue: from then on libcamera owns the request.
        const std::string why =
            "frame " + std::to_string(md.sequence) +
            (bad ? (request->status() == lc::Request::RequestCancelled ? " cancelled"
                                                                       : " flagged as damaged")
                 : " is empty");
        stream_->requeue(index);
        ++counters_.bad_frames;
        error_ = CameraError{CameraErrorKind::BadFrame, why};
        return ReadResult::BadFrame;
    }
    FrameView view = stream_->view(index);
    view.sequence = md.sequence;
    view.timestamp_ns = md.timestamp != 0 ? static_cast<std::int64_t>(md.timestamp) : monotonicNowNs();
    noteRate(request->metadata().get(lc::controls::FrameDuration), view);
    if (converted_) return deliverConverted(index, view, out);
    out = FrameRef(view, stream_, index);
    ++counters_.frames;
    return ReadResult::Ok;
}

void LibcameraCamera::noteRate(std::optional<std::int64_t> frame_duration_us,
                               const FrameView& frame) {
    if (frame_duration_us && *frame_duration_us > 0) {
        info_.fps = 1e6 / static_cast<double>(*frame_duration_us);
        return;
    }
    if (!limits_rate_ || info_.fps == 0.0) {
        // No word from the pipeline: the sensor's rate over the stream so far, dropped frames
        // included (they have sequence numbers too).
        if (!rate_start_) {
            rate_start_ = std::pair{frame.timestamp_ns, frame.sequence};
        } else if (const std::int64_t dt = frame.timestamp_ns - rate_start_->first;
                   dt >= 500'000'000 && frame.sequence > rate_start_->second) {
            info_.fps = 1e9 * static_cast<double>(frame.sequence - rate_start_->second) /
                        static_cast<double>(dt);
        }
    }
}

ReadResult LibcameraCamera::deliverConverted(std::uint32_t index, const FrameView& rgb,
                                             FrameRef& out) {
    const int slot = converted_->acquire();
    if (slot < 0) {
        stream_->requeue(index);  // every converted frame is still held downstream
        ++counters_.dropped;
        return ReadResult::WouldBlock;
    }
    std::vector<std::uint8_t>& dst = converted_->storage(slot);
    const std::size_t bytes = frameBytes(PixelFormat::Yuyv, rgb.width, rgb.height);
    if (dst.size() != bytes) dst.resize(bytes);  // once per slot
    const auto row_bytes = static_cast<std::ptrdiff_t>(rgb.width) * 2;
    for (int y = 0; y < rgb.height; ++y) {
        const std::uint8_t* src = rgb.plane[0] + static_cast<std::ptrdiff_t>(y) * rgb.stride[0];
        if (swap_rb_) {
            for (std::size_t i = 0; i < row_.size(); i += 3) {
                row_[i] = src[i + 2], row_[i + 1] = src[i + 1], row_[i + 2] = src[i];
            }
            src = row_.data();
        }
        bgrToYuyv(src, rgb.width * 3, rgb.width, 1, dst.data() + y * row_bytes);
    }
    stream_->requeue(index);
    FrameView yuyv = rgb;
    yuyv.format = PixelFormat::Yuyv;
    yuyv.plane[0] = dst.data();
    yuyv.stride[0] = rgb.width * 2;
    out = converted_->makeRef(slot, yuyv);
    ++counters_.frames;
    return ReadResult::Ok;
}


}  // namespace facebox
