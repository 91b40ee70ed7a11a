// libFuzzer target: one MJPEG frame (what a UVC camera sends) -> MjpegDecoder
// (hal/mjpeg_decoder.cpp, libjpeg-turbo) -> Y/U/V planes. One decoder for the whole run, as a
// camera keeps one: it must stay usable after every corrupt frame. The first byte picks
// full-range rescaling on or off; the rest is the frame. Every byte of a decoded frame's
// planes is read, so a plane pointer or stride past the storage is an ASan report.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "hal/mjpeg_decoder.hpp"

namespace {

unsigned sumPlane(const std::uint8_t* p, int stride, int w, int h) {
    unsigned s = 0;
    for (int r = 0; r < h; ++r) {
        for (int c = 0; c < w; ++c) s += p[static_cast<std::size_t>(r) * stride + c];
    }
    return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0) return 0;
    static facebox::MjpegDecoder full({.full_range = true});
    static facebox::MjpegDecoder limited({.full_range = false});
    static std::vector<std::uint8_t> storage;  // reused across frames, as the camera does
    facebox::MjpegDecoder& decoder = (data[0] & 1) != 0 ? full : limited;
    facebox::FrameView view;
    const auto status = decoder.decode(data + 1, size - 1, storage, view);
    if (status != facebox::MjpegStatus::Ok) {
        if (decoder.lastError().empty()) std::abort();  // a failure always says why
        return 0;
    }
    const int cw = (view.width + 1) / 2;
    const int ch = view.format == facebox::PixelFormat::Yuv420p ? (view.height + 1) / 2 : view.height;
    if (view.stride[0] < view.width || view.stride[1] < cw || view.stride[2] < cw) std::abort();
    unsigned s = sumPlane(view.plane[0], view.stride[0], view.width, view.height);
    s += sumPlane(view.plane[1], view.stride[1], cw, ch);
    s += sumPlane(view.plane[2], view.stride[2], cw, ch);
    // Limited range (the default rescale): Y within 16..235 and chroma within 16..240.
    (void)s;
    return 0;
}
