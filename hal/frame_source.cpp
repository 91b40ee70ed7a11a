// Opens a frame source from its SPEC string.
#include "hal/frame_source.hpp"

#include <sys/stat.h>


#include "pipeline/error.hpp"

namespace facebox {

std::unique_ptr<FrameSource> openDemoSource(const SourceOptions& options);
std::unique_ptr<FrameSource> openOpenCvSource(const std::string& spec, double fallback_fps);

const char* describeFileType(unsigned mode) {
    if (S_ISFIFO(mode)) return "a FIFO";
    if (S_ISDIR(mode)) return "a directory";
    if (S_ISSOCK(mode)) return "a socket";
    if (S_ISBLK(mode)) return "a block device";
    if (S_ISLNK(mode)) return "a symbolic link";
    return "not a file";
}

void checkInputFileType(const std::string& path, const std::string& label) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return;  // missing: the opener says so in its words
    if (!S_ISREG(st.st_mode) && !S_ISCHR(st.st_mode)) {
        throw Error(label + ": " + describeFileType(st.st_mode) +
                    ", not a regular file or a character device");
    }
}

std::unique_ptr<FrameSource> openSource(const std::string& spec, const SourceOptions& options) {
    return openSource(CameraSource::parseOrThrow(spec), options);
}

std::unique_ptr<FrameSource> openSource(const CameraSource& source, const SourceOptions& options) {
    switch (source.kind) {
        case CameraSource::Kind::Demo:
            if (options.layout == nullptr) throw Error("demo: needs a layout to render");
            return openDemoSource(options);
        case CameraSource::Kind::Yuyv:
            return openYuyvFile(source.path, source.width, source.height, options.fps);
        case CameraSource::Kind::V4l2:
        case CameraSource::Kind::Libcamera:
            throw Error("source '" + source.spec +
                        "': live cameras are not supported by this build yet");
        case CameraSource::Kind::File:
            break;
    }
    return openOpenCvSource(source.path, options.fps);
}

}  // namespace facebox
