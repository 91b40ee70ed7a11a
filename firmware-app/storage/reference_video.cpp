// The reference video (see reference_video.hpp).
//
// Hand-off: N slots, each with a frame buffer sized once and a `busy` flag; a single-producer
// single-consumer ring of slot indices. The pipeline takes a free slot, copies, writes the
// index at ring[produced % N] and publishes `produced`; the video thread reads up to it and
// clears `busy` when done. At most N slots are busy, so the ring never overwrites an unread
// index. No lock is shared with the pipeline.
//
// Muxing: libavformat's mov muxer on our own AVIOContext over a plain fd, so that a write's
// errno (ENOSPC, EROFS) is ours to report and fdatasync runs where we choose. The stream is
// AV_CODEC_ID_MJPEG described by codecpar only (no libavcodec encoder); time base 1/90000,
// pts = capture time since the first frame. The timecode track comes from the stream's
// "timecode" metadata; the muxer counts it at the stream's avg_frame_rate, so that is set to
// the timecode's rate (24..60), which also keeps it right when the camera runs at another
// rate. ffprobe reads the video's own rate from the sample times.
#include "firmware-app/storage/reference_video.hpp"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

extern "C" {
#include <libavformat/avformat.h>
#include <libavutil/avutil.h>
#include <libavutil/mathematics.h>
}

#include "firmware-app/storage/io_error.hpp"
#include "hal/camera.hpp"  // copyFrame, frameBytes
#include "hal/frame_jpeg.hpp"

namespace facebox {
namespace {

constexpr int kIoBufferBytes = 64 * 1024;
constexpr AVRational kTimeBase{1, 90000};  // the usual video clock: every rate's frame is whole
constexpr std::int64_t kFragmentUs = 500'000;
constexpr auto kSyncEvery = std::chrono::milliseconds(500);

std::string avError(int code) {
    char text[AV_ERROR_MAX_STRING_SIZE] = {};
    av_strerror(code, text, sizeof text);
    return text;
}

struct Slot {
    std::vector<std::uint8_t> bytes;
    FrameView view;
    std::int64_t timestamp_ns = 0;
    Timecode timecode;
    std::atomic<bool> busy{false};
};

}  // namespace

struct ReferenceVideo::Impl {
    ReferenceVideoOptions opt;
    int out_w = 0, out_h = 0;
    AVRational fps_q{30, 1};

    // File and muxer (video thread once started).
    int fd = -1;
    AVFormatContext* oc = nullptr;
    AVIOContext* pb = nullptr;
    AVStream* st = nullptr;
    AVPacket* pkt = nullptr;
    std::int64_t pos = 0;  // the write callback's file position
    int write_errno = 0;   // the first failed write's errno
    std::int64_t first_ns = 0;
    std::int64_t last_pts = -1;
    std::int64_t frame_ticks = 0;  // the nominal frame duration in st->time_base
    std::chrono::steady_clock::time_point last_sync{};

    // Hand-off.
    std::unique_ptr<Slot[]> slots;
    std::unique_ptr<int[]> ring;
    int nslots = 0;
    std::atomic<std::uint64_t> produced{0};
    std::uint64_t consumed = 0;  // the video thread's; read by close() after the join
    std::atomic<bool> accepting{true};
    std::atomic<bool> closing{false};
    int wake_fd = -1;
    std::thread thread;

    // Counters (atomics: stats() reads them from any thread).
    std::atomic<std::uint64_t> offered{0}, written{0}, dropped{0}, bytes{0};
    std::atomic<bool> failed{false};
    mutable std::mutex error_mutex;
    std::string error;
    int error_code = 0;
    bool closed = false;  // close()'s caller only
    ReferenceVideoStats final_stats;

    std::unique_ptr<FrameScaler> scaler;
    std::unique_ptr<JpegEncoder> encoder;

    ~Impl() {
        av_packet_free(&pkt);
        if (pb != nullptr) {
            av_freep(&pb->buffer);
            avio_context_free(&pb);
        }
        avformat_free_context(oc);
        if (fd >= 0) ::close(fd);
        if (wake_fd >= 0) ::close(wake_fd);
    }

    void fail(const std::string& why, int code) {
        std::lock_guard lock(error_mutex);
        if (failed.load()) return;
        error = why;
        error_code = code;
        failed.store(true);
    }

    static int writePacket(void* opaque, std::uint8_t* buf, int size) {
        auto* self = static_cast<Impl*>(opaque);
        int done = 0;
        while (done < size) {
            const ssize_t n = ::pwrite(self->fd, buf + done, static_cast<std::size_t>(size - done),
                                       self->pos + done);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) {
                const int code = n < 0 ? errno : ENOSPC;
                if (self->write_errno == 0) self->write_errno = code;
                return AVERROR(code);
            }
            done += static_cast<int>(n);
        }
        self->pos += size;
        self->bytes.store(
            std::max<std::uint64_t>(self->bytes.load(), static_cast<std::uint64_t>(self->pos)));
        return size;
    }

    static std::int64_t seek(void* opaque, std::int64_t offset, int whence) {
        auto* self = static_cast<Impl*>(opaque);
        switch (whence & ~AVSEEK_FORCE) {
            case SEEK_SET:
                self->pos = offset;
                return self->pos;
            case SEEK_CUR:
                self->pos += offset;
                return self->pos;
            case SEEK_END:
            case AVSEEK_SIZE: {
                const off_t end = ::lseek(self->fd, 0, SEEK_END);
                if (end < 0) return AVERROR(errno);
                if ((whence & ~AVSEEK_FORCE) == AVSEEK_SIZE) return end;
                self->pos = end + offset;
                return self->pos;
            }
            default:
                return AVERROR(EINVAL);
        }
    }

    void open();
    void loop();
    void encode(Slot& slot);
    void sync();
    void finish();
    void writeHeader(const Timecode& start);
    bool header_written = false;
};

void ReferenceVideo::Impl::open() {
    if (opt.width <= 0 || opt.height <= 0) throw Error("reference video: no frame size");
    if (opt.out_width < 2 || opt.out_width % 2 != 0) {
        throw Error("reference video: width must be even, got " + std::to_string(opt.out_width));
    }
    if (!(opt.fps > 0.0)) throw Error("reference video: no frame rate");
    if (!isTimecodeRate(opt.start.rate)) {
        throw Error("reference video: timecode rate " + std::to_string(opt.start.rate));
    }
    out_w = opt.out_width;
    out_h = scaledHeight(opt.width, opt.height, out_w, true);
    fps_q = av_d2q(opt.fps, 1001000);

    fd = ::open(opt.path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throw IoError("reference video: " + opt.path, errno);

    if (avformat_alloc_output_context2(&oc, nullptr, "mov", nullptr) < 0 || oc == nullptr) {
        throw Error("reference video: libavformat has no mov muxer");
    }
    auto* buffer = static_cast<unsigned char*>(av_malloc(kIoBufferBytes));
    if (buffer == nullptr) throw Error("reference video: out of memory");
    pb = avio_alloc_context(buffer, kIoBufferBytes, 1, this, nullptr, &Impl::writePacket,
                            &Impl::seek);
    if (pb == nullptr) {
        av_free(buffer);
        throw Error("reference video: out of memory");
    }
    pb->seekable = AVIO_SEEKABLE_NORMAL;
    oc->pb = pb;
    oc->flags |= AVFMT_FLAG_CUSTOM_IO | AVFMT_FLAG_FLUSH_PACKETS;

    st = avformat_new_stream(oc, nullptr);
    if (st == nullptr) throw Error("reference video: out of memory");
    st->time_base = kTimeBase;
    st->avg_frame_rate = AVRational{opt.start.rate, 1};  // the tmcd track's rate (see top)
    st->r_frame_rate = fps_q;
    frame_ticks = std::max<std::int64_t>(1, av_rescale_q(1, av_inv_q(fps_q), st->time_base));
    AVCodecParameters* par = st->codecpar;
    par->codec_type = AVMEDIA_TYPE_VIDEO;
    par->codec_id = AV_CODEC_ID_MJPEG;
    par->codec_tag = 0;
    par->width = out_w;
    par->height = out_h;
    par->format = AV_PIX_FMT_YUVJ420P;
    par->color_range = AVCOL_RANGE_JPEG;
    par->color_space = AVCOL_SPC_BT470BG;
    par->chroma_location = AVCHROMA_LOC_CENTER;
    par->sample_aspect_ratio = AVRational{1, 1};
    if (!opt.start_from_first_frame) writeHeader(opt.start);

    pkt = av_packet_alloc();
    if (pkt == nullptr) throw Error("reference video: out of memory");
    scaler = std::make_unique<FrameScaler>();
    encoder = std::make_unique<JpegEncoder>(opt.quality);

    nslots = std::max(1, opt.slots);
    slots = std::make_unique<Slot[]>(static_cast<std::size_t>(nslots));
    ring = std::make_unique<int[]>(static_cast<std::size_t>(nslots));
    const std::size_t frame_bytes = frameBytes(opt.format, opt.width, opt.height);
    for (int i = 0; i < nslots; ++i) slots[i].bytes.resize(frame_bytes);
    wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (wake_fd < 0) throw IoError("reference video: eventfd", errno);
    last_sync = std::chrono::steady_clock::now();
}

// The stream's timecode (the tmcd track's start) and the header; throws like open().
void ReferenceVideo::Impl::writeHeader(const Timecode& start) {
    header_written = true;
    Timecode tc = start;
    tc.rate = opt.start.rate;  // the configured rate, whatever the frame says
    av_dict_set(&st->metadata, "timecode", formatTimecode(tc).c_str(), 0);

    AVDictionary* mux = nullptr;
    if (opt.fragmented) {
        av_dict_set(&mux, "movflags", "empty_moov+frag_keyframe", 0);
        av_dict_set_int(&mux, "min_frag_duration", kFragmentUs, 0);
    }
    const int rc = avformat_write_header(oc, &mux);
    av_dict_free(&mux);
    if (rc < 0 || pb->error < 0 || write_errno != 0) {
        if (write_errno != 0) throw IoError("reference video: " + opt.path, write_errno);
        throw Error("reference video: " + opt.path + ": " + avError(rc < 0 ? rc : pb->error));
    }
    avio_flush(pb);
    if (write_errno != 0) throw IoError("reference video: " + opt.path, write_errno);
}

void ReferenceVideo::Impl::loop() {
    for (;;) {
        // The closing flag is read before `produced`: every frame published before close()
        // set it is encoded.
        const bool stop = closing.load(std::memory_order_acquire);
        const std::uint64_t available = produced.load(std::memory_order_acquire);
        while (consumed < available) {
            Slot& slot = slots[ring[consumed % static_cast<std::uint64_t>(nslots)]];
            if (failed.load()) {
                dropped.fetch_add(1);
            } else {
                try {
                    encode(slot);
                } catch (const std::exception& e) {  // OpenCV or bad_alloc: the video ends here
                    fail(std::string("reference video: ") + e.what(), 0);
                    dropped.fetch_add(1);
                }
            }
            slot.busy.store(false, std::memory_order_release);
            ++consumed;
        }
        if (stop) break;
        pollfd p{wake_fd, POLLIN, 0};
        if (::poll(&p, 1, 1000) > 0) {
            std::uint64_t n = 0;
            [[maybe_unused]] const ssize_t r = ::read(wake_fd, &n, sizeof n);
        }
    }
    finish();
}

void ReferenceVideo::Impl::encode(Slot& slot) {
    if (!header_written) writeHeader(slot.timecode);  // throws: the video fails (loop())
    if (opt.before_encode) opt.before_encode();
    const Nv12View small = scaler->scale(slot.view, out_w, out_h);
    const std::span<const std::uint8_t> jpeg = encoder->encodeNv12(small, out_w, out_h);
    if (jpeg.empty()) {
        fail("reference video: JPEG encoding failed", 0);
        dropped.fetch_add(1);
        return;
    }
    if (written.load() == 0 && last_pts < 0) first_ns = slot.timestamp_ns;
    std::int64_t pts =
        av_rescale_q(slot.timestamp_ns - first_ns, AVRational{1, 1'000'000'000}, st->time_base);
    pts = std::max(pts, last_pts + 1);  // a clock that stood still or stepped back
    pkt->data = const_cast<std::uint8_t*>(jpeg.data());
    pkt->size = static_cast<int>(jpeg.size());
    pkt->stream_index = st->index;
    pkt->pts = pkt->dts = pts;
    pkt->duration = frame_ticks;
    pkt->flags = AV_PKT_FLAG_KEY;
    const int rc = av_write_frame(oc, pkt);
    if (rc < 0 || write_errno != 0) {
        if (write_errno != 0) {
            fail(IoError("reference video: " + opt.path, write_errno).what(), write_errno);
        } else {
            fail("reference video: " + opt.path + ": " + avError(rc), 0);
        }
        dropped.fetch_add(1);
        return;
    }
    last_pts = pts;
    written.fetch_add(1);
    if (std::chrono::steady_clock::now() - last_sync >= kSyncEvery) sync();
}

// What the muxer has handed to write() (whole fragments, with FLUSH_PACKETS) to the disk.
void ReferenceVideo::Impl::sync() {
    last_sync = std::chrono::steady_clock::now();
    if (::fdatasync(fd) != 0 && errno != EINVAL) {
        fail(IoError("reference video: " + opt.path, errno).what(), errno);
    }
}

void ReferenceVideo::Impl::finish() {
    if (!failed.load() && !header_written) {
        try {
            writeHeader(opt.start);  // no frame came: an empty video, readable
        } catch (const std::exception& e) {
            fail(e.what(), write_errno);
        }
    }
    if (!failed.load()) {
        const int rc = av_write_trailer(oc);
        if (rc < 0 || write_errno != 0) {
            if (write_errno != 0) {
                fail(IoError("reference video: " + opt.path, write_errno).what(), write_errno);
            } else {
                fail("reference video: " + opt.path + ": " + avError(rc), 0);
            }
        } else {
            sync();
        }
    }
    if (::close(fd) != 0 && !failed.load()) {
        fail(IoError("reference video: " + opt.path, errno).what(), errno);
    }
    fd = -1;
}

ReferenceVideo::ReferenceVideo(ReferenceVideoOptions options) : impl_(std::make_unique<Impl>()) {
    impl_->opt = std::move(options);
    impl_->open();
    impl_->thread = std::thread([impl = impl_.get()] {
        pthread_setname_np(pthread_self(), "fb-video");
        impl->loop();
    });
}

ReferenceVideo::~ReferenceVideo() {
    close();
}

bool ReferenceVideo::offer(const FrameView& frame, std::int64_t capture_timestamp_ns) noexcept {
    return offer(frame, capture_timestamp_ns, impl_->opt.start);
}

bool ReferenceVideo::offer(const FrameView& frame, std::int64_t capture_timestamp_ns,
                           const Timecode& timecode) noexcept {
    Impl& m = *impl_;
    if (!m.accepting.load(std::memory_order_acquire)) return false;
    m.offered.fetch_add(1, std::memory_order_relaxed);
    if (m.failed.load(std::memory_order_relaxed) || frame.format != m.opt.format ||
        frame.width != m.opt.width || frame.height != m.opt.height || !usableFrame(frame)) {
        m.dropped.fetch_add(1, std::memory_order_relaxed);
        return false;
    }
    Slot* slot = nullptr;
    int index = 0;
    for (; index < m.nslots; ++index) {
        if (!m.slots[index].busy.load(std::memory_order_acquire)) {
            slot = &m.slots[index];
            break;
        }
    }
    if (slot == nullptr) {
        m.dropped.fetch_add(1, std::memory_order_relaxed);
        return false;
    }
    slot->busy.store(true, std::memory_order_relaxed);
    slot->view = copyFrame(frame, slot->bytes);  // sized at open: no allocation
    slot->timestamp_ns = capture_timestamp_ns;
    slot->timecode = timecode;
    const std::uint64_t p = m.produced.load(std::memory_order_relaxed);
    m.ring[p % static_cast<std::uint64_t>(m.nslots)] = index;
    m.produced.store(p + 1, std::memory_order_release);
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t r = ::write(m.wake_fd, &one, sizeof one);
    return true;
}

ReferenceVideoStats ReferenceVideo::close() noexcept {
    Impl& m = *impl_;
    if (m.closed) return m.final_stats;
    m.closed = true;
    m.accepting.store(false, std::memory_order_release);
    m.closing.store(true, std::memory_order_release);
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t r = ::write(m.wake_fd, &one, sizeof one);
    if (m.thread.joinable()) m.thread.join();
    // An offer that raced close() (published after the thread's last look): not in the file.
    m.dropped.fetch_add(m.produced.load() - m.consumed);
    m.final_stats = stats();
    return m.final_stats;
}

ReferenceVideoStats ReferenceVideo::stats() const {
    const Impl& m = *impl_;
    ReferenceVideoStats s;
    s.offered = m.offered.load();
    s.written = m.written.load();
    s.dropped = m.dropped.load();
    s.bytes = m.bytes.load();
    s.failed = m.failed.load();
    std::lock_guard lock(m.error_mutex);
    s.error = m.error;
    s.error_code = m.error_code;
    return s;
}

bool ReferenceVideo::failed() const {
    return impl_->failed.load();
}

int ReferenceVideo::outWidth() const {
    return impl_->out_w;
}

int ReferenceVideo::outHeight() const {
    return impl_->out_h;
}

}  // namespace facebox
