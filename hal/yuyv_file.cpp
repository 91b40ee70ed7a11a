// Raw YUYV file source: frames back to back, as `v4l2-ctl --stream-to` writes them. A file
// that ends inside a frame yields ReadStatus::Truncated for that frame, never a partial frame.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

#include "hal/frame_source.hpp"
#include "pipeline/error.hpp"
#include "pipeline/limits.hpp"

namespace facebox {
namespace {

// Opens `path` for reading if it is a regular file or a character device (/dev/zero, a capture
// node). A FIFO would block open() or read() forever, a directory or socket cannot be read as
// frames: refused before anything is read. O_NONBLOCK keeps open() of a FIFO from blocking.
std::FILE* openInputFile(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) throw Error("yuyv:" + path + ": cannot open: " + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !(S_ISREG(st.st_mode) || S_ISCHR(st.st_mode))) {
        ::close(fd);
        throw Error("yuyv:" + path + ": " + describeFileType(st.st_mode) +
                    ", not a regular file or a character device");
    }
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
    std::FILE* file = ::fdopen(fd, "rb");
    if (file == nullptr) {
        const int err = errno;
        ::close(fd);
        throw Error("yuyv:" + path + ": cannot open: " + std::strerror(err));
    }
    return file;
}

class YuyvFileSource final : public FrameSource {
public:
    YuyvFileSource(const std::string& path, int width, int height, double fps) : path_(path) {
        // The size is checked before the frame buffer exists: a typo must not allocate GBs.
        if (width <= 0 || height <= 0 || width % 2 != 0 || width > kMaxFrameSide ||
            height > kMaxFrameSide) {
            throw Error("yuyv:" + path + ": bad frame size " + std::to_string(width) + "x" +
                        std::to_string(height) + " (width must be even, both 1 to " +
                        std::to_string(kMaxFrameSide) + ")");
        }
        file_ = openInputFile(path);
        buffer_.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 2);
        struct stat st {};
        if (fstat(fileno(file_), &st) == 0 && S_ISREG(st.st_mode)) {
            const auto size = static_cast<std::uint64_t>(st.st_size);
            info_.frames = static_cast<std::int64_t>(size / buffer_.size());
            trailing_ = size % buffer_.size();
        }
        info_.width = width;
        info_.height = height;
        info_.fps = fps;
        info_.description = "yuyv file " + path + ", " + std::to_string(width) + "x" +
                            std::to_string(height);
        if (info_.frames == 0 && trailing_ > 0) {
            info_.description += " (smaller than one frame)";
        }
    }
    ~YuyvFileSource() override {
        if (file_ != nullptr) std::fclose(file_);
    }
    YuyvFileSource(const YuyvFileSource&) = delete;
    YuyvFileSource& operator=(const YuyvFileSource&) = delete;

    [[nodiscard]] const SourceInfo& info() const override { return info_; }

    ReadStatus read(FrameView& frame) override {
        const std::size_t got = std::fread(buffer_.data(), 1, buffer_.size(), file_);
        if (got == 0) return std::ferror(file_) != 0 ? ReadStatus::BadFrame : ReadStatus::End;
        if (got < buffer_.size()) return ReadStatus::Truncated;
        frame = FrameView{};
        frame.format = PixelFormat::Yuyv;
        frame.width = info_.width;
        frame.height = info_.height;
        frame.plane[0] = buffer_.data();
        frame.stride[0] = info_.width * 2;
        frame.sequence = next_;
        frame.timestamp_ns = static_cast<std::int64_t>(static_cast<double>(next_) * 1e9 /
                                                       (info_.fps > 0 ? info_.fps : 30.0));
        ++next_;
        return ReadStatus::Ok;
    }

private:
    std::string path_;
    std::FILE* file_ = nullptr;
    std::vector<std::uint8_t> buffer_;
    SourceInfo info_;
    std::uint64_t trailing_ = 0;
    std::uint64_t next_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> openYuyvFile(const std::string& path, int width, int height,
                                          double fps) {
    return std::make_unique<YuyvFileSource>(path, width, height, fps);
}

}  // namespace facebox
