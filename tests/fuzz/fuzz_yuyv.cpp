// libFuzzer target: the raw-frame source, `yuyv:PATH@WIDTHxHEIGHT` (hal/frame_source.cpp's
// source string, hal/yuyv_file.cpp's reader). Input: the size text up to the first newline,
// then the file's bytes, written to a temp file; openSource("yuyv:TMP@<size text>") and every
// frame read until End, Truncated or BadFrame. Rejections must be facebox::Error; a frame must
// be the size it claims (each byte is read). Frames are kept small: sizes over 64 KiB a frame
// are not tried (bounding a source's size is the config's and camera source's job).
#include <unistd.h>

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <string_view>

#include "hal/frame_source.hpp"
#include "pipeline/error.hpp"

namespace facebox {
// frame_source.cpp can also open these; the fuzz build has neither.
std::unique_ptr<FrameSource> openDemoSource(const SourceOptions&) {
    throw Error("demo: is not in the fuzz build");
}
std::unique_ptr<FrameSource> openOpenCvSource(const std::string& spec, double) {
    throw Error("'" + spec + "': OpenCV is not in the fuzz build");
}
}  // namespace facebox

namespace {

// One temp file for the whole run, removed at exit.
struct TempFile {
    std::string path;
    TempFile() {
        char tmpl[] = "/tmp/facebox-fuzz-yuyv-XXXXXX";
        const int fd = ::mkstemp(tmpl);
        if (fd < 0) std::abort();
        ::close(fd);
        path = tmpl;
    }
    ~TempFile() { ::unlink(path.c_str()); }
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;
};

const std::string& tempPath() {
    static const TempFile file;
    return file.path;
}

// The size as the source will read it, to skip the large ones (see above).
bool tooLarge(std::string_view size_text) {
    const auto at = size_text.find('x');
    if (at == std::string_view::npos) return false;
    long long w = 0;
    long long h = 0;
    const auto a = std::from_chars(size_text.data(), size_text.data() + at, w);
    const auto b = std::from_chars(size_text.data() + at + 1, size_text.data() + size_text.size(), h);
    if (a.ec != std::errc() || b.ec != std::errc()) return false;
    return w > 0 && h > 0 && (w > 65536 || h > 65536 || w * h * 2 > 64 * 1024);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view input(reinterpret_cast<const char*>(data), size);
    const auto nl = input.find('\n');
    if (nl == std::string_view::npos || nl > 64) return 0;
    const std::string_view size_text = input.substr(0, nl);
    const std::string_view file = input.substr(nl + 1);
    if (tooLarge(size_text)) return 0;

    const std::string& path = tempPath();
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (f == nullptr) std::abort();
    if (!file.empty() && std::fwrite(file.data(), 1, file.size(), f) != file.size()) std::abort();
    std::fclose(f);

    std::unique_ptr<facebox::FrameSource> source;
    try {
        source = facebox::openSource("yuyv:" + path + "@" + std::string(size_text), facebox::SourceOptions{});
    } catch (const facebox::Error&) {
        return 0;  // rejected with a message: fine
    }
    const facebox::SourceInfo& info = source->info();
    if (info.width <= 0 || info.height <= 0 || info.width % 2 != 0) std::abort();
    const std::size_t frame_bytes = static_cast<std::size_t>(info.width) * info.height * 2;
    if (info.frames >= 0 && static_cast<std::size_t>(info.frames) != file.size() / frame_bytes) std::abort();
    std::size_t frames = 0;
    unsigned sum = 0;
    for (;;) {
        facebox::FrameView view;
        const facebox::ReadStatus status = source->read(view);
        if (status != facebox::ReadStatus::Ok) {
            const bool whole = file.size() % frame_bytes == 0;
            if (status == facebox::ReadStatus::Truncated && whole) std::abort();
            if (status == facebox::ReadStatus::End && !whole) std::abort();
            break;
        }
        if (view.width != info.width || view.height != info.height || view.stride[0] < view.width * 2) {
            std::abort();
        }
        for (int r = 0; r < view.height; ++r) {
            for (int c = 0; c < view.width * 2; ++c) sum += view.plane[0][static_cast<std::size_t>(r) * view.stride[0] + c];
        }
        ++frames;
    }
    if (frames != file.size() / frame_bytes) std::abort();
    (void)sum;
    return 0;
}
