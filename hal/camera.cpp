// The backend-independent parts of the camera interface (see camera.hpp): names for states and
// errors, FrameRef's hand-back, the FrameSlots pool and frame copies.
#include "hal/camera.hpp"

#include <cstring>

namespace facebox {

const char* toString(CameraState state) {
    switch (state) {
        case CameraState::Absent:
            return "absent";
        case CameraState::Opening:
            return "opening";
        case CameraState::Streaming:
            return "streaming";
        case CameraState::Lost:
            return "lost";
    }
    return "?";
}

const char* toString(CameraErrorKind kind) {
    switch (kind) {
        case CameraErrorKind::NoDevice:
            return "no device";
        case CameraErrorKind::Busy:
            return "busy";
        case CameraErrorKind::BadFormat:
            return "bad format";
        case CameraErrorKind::BadControl:
            return "bad control";
        case CameraErrorKind::Timeout:
            return "timeout";
        case CameraErrorKind::BadFrame:
            return "bad frame";
        case CameraErrorKind::Io:
            return "i/o error";
    }
    return "?";
}

std::string describe(const CameraError& error) {
    return std::string(toString(error.kind)) + ": " + error.message;
}

FrameRef& FrameRef::operator=(FrameRef&& other) noexcept {
    if (this != &other) {
        reset();
        view_ = other.view_;
        owner_ = std::move(other.owner_);
        slot_ = other.slot_;
    }
    return *this;
}

void FrameRef::reset() noexcept {
    if (owner_) {
        owner_->releaseFrame(slot_);
        owner_.reset();
    }
    view_ = FrameView{};
}

CameraResult Camera::fail(CameraErrorKind kind, std::string message) {
    error_ = CameraError{kind, std::move(message)};
    return CameraResult{error_};
}

CameraResult Camera::wrongState(const char* call) {
    return fail(CameraErrorKind::Io,
                std::string(call) + "() called while the camera is " + toString(state_));
}

FrameSlots::FrameSlots(int count)
    : storage_(static_cast<std::size_t>(count)),
      in_use_(std::make_unique<std::atomic<bool>[]>(static_cast<std::size_t>(count))) {
    for (int i = 0; i < count; ++i) in_use_[i].store(false);
}

int FrameSlots::acquire() {
    for (int i = 0; i < count(); ++i) {
        bool expected = false;
        if (in_use_[i].compare_exchange_strong(expected, true, std::memory_order_acquire)) {
            return i;
        }
    }
    return -1;
}

void FrameSlots::releaseFrame(std::uint32_t slot) noexcept {
    if (slot < storage_.size()) in_use_[slot].store(false, std::memory_order_release);
}

FrameRef FrameSlots::makeRef(int slot, const FrameView& view) {
    return FrameRef(view, shared_from_this(), static_cast<std::uint32_t>(slot));
}

std::size_t frameBytes(PixelFormat format, int width, int height) {
    const auto w = static_cast<std::size_t>(width);
    const auto h = static_cast<std::size_t>(height);
    const std::size_t cw = (w + 1) / 2;
    const std::size_t ch = (h + 1) / 2;
    switch (format) {
        case PixelFormat::Yuyv:
            return w * h * 2;
        case PixelFormat::Yuv422p:
            return w * h + 2 * cw * h;
        case PixelFormat::Yuv420p:
        case PixelFormat::Nv12:  // one UV plane holding both, same bytes
            return w * h + 2 * cw * ch;
    }
    return 0;
}

namespace {

void copyPlane(const std::uint8_t* src, int src_stride, std::uint8_t* dst, int row_bytes,
               int rows) {
    for (int r = 0; r < rows; ++r) {
        std::memcpy(dst + static_cast<std::ptrdiff_t>(r) * row_bytes,
                    src + static_cast<std::ptrdiff_t>(r) * src_stride,
                    static_cast<std::size_t>(row_bytes));
    }
}

}  // namespace

FrameView copyFrame(const FrameView& src, std::vector<std::uint8_t>& dst) {
    const std::size_t bytes = frameBytes(src.format, src.width, src.height);
    if (dst.size() < bytes) dst.resize(bytes);
    FrameView out = src;
    const int cw = (src.width + 1) / 2;
    const int ch = (src.height + 1) / 2;
    std::uint8_t* p = dst.data();
    // (row bytes, rows) of each plane, in order.
    int planes[3][2] = {{0, 0}, {0, 0}, {0, 0}};
    int count = 1;
    switch (src.format) {
        case PixelFormat::Yuyv:
            planes[0][0] = src.width * 2, planes[0][1] = src.height;
            break;
        case PixelFormat::Yuv422p:
        case PixelFormat::Yuv420p: {
            const int crows = src.format == PixelFormat::Yuv422p ? src.height : ch;
            planes[0][0] = src.width, planes[0][1] = src.height;
            planes[1][0] = cw, planes[1][1] = crows;
            planes[2][0] = cw, planes[2][1] = crows;
            count = 3;
            break;
        }
        case PixelFormat::Nv12:
            planes[0][0] = src.width, planes[0][1] = src.height;
            planes[1][0] = cw * 2, planes[1][1] = ch;
            count = 2;
            break;
    }
    for (int i = 0; i < 3; ++i) {
        out.plane[i] = nullptr;
        out.stride[i] = 0;
    }
    for (int i = 0; i < count; ++i) {
        copyPlane(src.plane[i], src.stride[i], p, planes[i][0], planes[i][1]);
        out.plane[i] = p;
        out.stride[i] = planes[i][0];
        p += static_cast<std::ptrdiff_t>(planes[i][0]) * planes[i][1];
    }
    return out;
}

}  // namespace facebox
