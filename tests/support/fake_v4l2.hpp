// A fake V4L2 capture device behind the V4l2Sys seam, so the real V4L2 backend's ioctl code
// runs in unit tests: formats and frame sizes, frame rates, controls (with a menu, a control
// class entry, and an exposure control that is inactive until auto exposure is set to manual,
// as on UVC), mmap buffers with the kernel's queue/dequeue rules, and an eventfd as the node's
// fd so poll() works. unplug() makes every call fail like a removed device (ENODEV).
// Frame sizes may be ranges and frame rates per size or ranges, as `facebox devices` lists.
//
// It models the kernel as the V4L2 spec describes it, so it proves our side of the contract,
// not a driver's: vivid and v4l2loopback in the VM harness (issue 6) are the real check.
#pragma once

#include <linux/videodev2.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <deque>
#include <string>
#include <vector>

#include "hal/v4l2_camera.hpp"

namespace facebox::testing {

struct FakeFormat {
    std::uint32_t fourcc;
    std::vector<std::pair<std::uint32_t, std::uint32_t>> sizes;
};

// A format whose VIDIOC_ENUM_FRAMESIZES answer is one stepwise or continuous range.
struct FakeSizeRange {
    std::uint32_t fourcc;
    std::uint32_t type;  // V4L2_FRMSIZE_TYPE_STEPWISE or _CONTINUOUS
    v4l2_frmsize_stepwise range;
};

// The frame rates VIDIOC_ENUM_FRAMEINTERVALS gives at one size, instead of `rates`.
struct FakeSizeRates {
    std::uint32_t width, height;
    std::vector<double> rates;
};

struct FakeControl {
    std::uint32_t id;
    std::string name;
    std::uint32_t type;
    std::int64_t minimum, maximum, step, default_value, value;
    std::uint32_t flags = 0;
    std::vector<std::string> menu;  // by index; "" is a hole
};

class FakeV4l2 final : public V4l2Sys {
  public:
    // ---- what the device offers (set before open) ----
    std::string path = "/dev/video7";
    std::vector<FakeFormat> formats = {{V4L2_PIX_FMT_YUYV, {{640, 480}, {1280, 720}}}};
    std::vector<double> rates = {30.0, 15.0};
    std::vector<FakeSizeRange> size_ranges;  // checked before `formats` by ENUM_FRAMESIZES
    std::vector<FakeSizeRates> size_rates;   // per-size ENUM_FRAMEINTERVALS answers
    // Set: ENUM_FRAMEINTERVALS answers this one range (_STEPWISE or _CONTINUOUS) everywhere.
    std::uint32_t interval_range_type = 0;
    v4l2_frmival_stepwise interval_range{};
    int open_error = 0;  // open() fails with this errno (EACCES: not in group video)
    std::vector<FakeControl> controls = defaultControls();
    bool present = true;
    bool capture = true;
    bool busy = false;               // another process owns the buffer queue
    std::uint32_t line_padding = 0;  // bytes per YUYV line beyond width * 2
    std::uint32_t max_buffers = 4;

    // ---- observable state ----
    int fd = -1;
    int opens = 0;
    int open_flags = 0;
    int mapped = 0;
    bool streaming = false;
    std::uint32_t fourcc = 0, width = 0, height = 0, bytesperline = 0, sizeimage = 0;
    double fps = 30.0;

    static std::vector<FakeControl> defaultControls() {
        return {
            {V4L2_CID_USER_CLASS, "User Controls", V4L2_CTRL_TYPE_CTRL_CLASS, 0, 0, 0, 0, 0},
            {V4L2_CID_BRIGHTNESS, "Brightness", V4L2_CTRL_TYPE_INTEGER, -64, 64, 1, 0, 0},
            {V4L2_CID_AUTO_WHITE_BALANCE, "White Balance, Automatic", V4L2_CTRL_TYPE_BOOLEAN, 0, 1,
             1, 1, 1},
            {V4L2_CID_POWER_LINE_FREQUENCY,
             "Power Line Frequency",
             V4L2_CTRL_TYPE_MENU,
             0,
             2,
             1,
             1,
             1,
             0,
             {"Disabled", "50 Hz", "60 Hz"}},
            {V4L2_CID_CAMERA_CLASS, "Camera Controls", V4L2_CTRL_TYPE_CTRL_CLASS, 0, 0, 0, 0, 0},
            {V4L2_CID_EXPOSURE_AUTO,
             "Auto Exposure",
             V4L2_CTRL_TYPE_MENU,
             0,
             3,
             1,
             3,
             3,
             0,
             {"", "Manual Mode", "", "Aperture Priority Mode"}},
            {V4L2_CID_EXPOSURE_ABSOLUTE, "Exposure Time, Absolute", V4L2_CTRL_TYPE_INTEGER, 3, 2047,
             1, 250, 250, V4L2_CTRL_FLAG_INACTIVE},
        };
    }

    // A frame arrives from the sensor: into the oldest queued buffer, if there is one (else
    // the hardware drops it, and the sequence number still advances).
    bool deliver(const std::vector<std::uint8_t>& bytes, std::uint32_t flags = 0) {
        const std::uint32_t seq = sequence_++;
        if (!streaming || queued_.empty()) return false;
        const std::uint32_t index = queued_.front();
        queued_.pop_front();
        std::vector<std::uint8_t>& b = buffers_[index];
        const std::size_t n = std::min(bytes.size(), b.size());
        std::memcpy(b.data(), bytes.data(), n);
        done_.push_back({index, static_cast<std::uint32_t>(n), flags, seq});
        signal();
        return true;
    }
    void skipSequence(std::uint32_t n) { sequence_ += n; }
    void unplug() {
        present = false;
        signal();  // a real node polls POLLERR once unregistered
    }
    // Plugged back in: a new device instance, nothing left of the old one's buffers (a frame
    // still held from before must not be read any more, unlike with a real kernel).
    void replug() {
        present = true;
        streaming = false;
        buffers_.clear();
        queued_.clear();
        done_.clear();
    }
    [[nodiscard]] std::size_t queuedCount() const { return queued_.size(); }

    // ---- V4l2Sys ----
    int open(const char* p, int flags) override {
        if (!present || path != p) return fail(ENOENT);
        if (open_error != 0) return fail(open_error);
        open_flags = flags;
        fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
        ++opens;
        return fd;
    }
    int close(int f) override {
        if (f != fd) return ::close(f);  // an fd of the device before an unplug
        {
            ::close(fd);
            fd = -1;
            streaming = false;
            buffers_.clear();
            queued_.clear();
            done_.clear();
        }
        return 0;
    }
    void* mmap(std::size_t length, int /*fd*/, std::int64_t offset) override {
        const auto index = static_cast<std::size_t>(offset / kOffsetStep);
        if (!present) return fail(ENODEV), MAP_FAILED;
        if (index >= buffers_.size() || length > buffers_[index].size())
            return fail(EINVAL), MAP_FAILED;
        ++mapped;
        return buffers_[index].data();
    }
    int munmap(void* /*address*/, std::size_t /*length*/) override {
        --mapped;
        return 0;
    }
    int ioctl(int f, unsigned long request, void* arg) override {
        if (f != fd || fd < 0) return fail(EBADF);
        if (!present) return fail(ENODEV);
        const int err = dispatch(request, arg);
        return err == 0 ? 0 : fail(err);
    }

  private:
    static constexpr std::int64_t kOffsetStep = 1 << 24;
    struct Done {
        std::uint32_t index, bytesused, flags, sequence;
    };

    static int fail(int err) {
        errno = err;
        return -1;
    }
    void signal() const {
        if (fd < 0) return;
        const std::uint64_t one = 1;
        [[maybe_unused]] const auto n = ::write(fd, &one, sizeof one);
    }
    void drain() const {
        std::uint64_t v = 0;
        [[maybe_unused]] const auto n = ::read(fd, &v, sizeof v);
    }

    int dispatch(unsigned long request, void* arg) {
        switch (request) {
            case VIDIOC_QUERYCAP:
                return querycap(static_cast<v4l2_capability*>(arg));
            case VIDIOC_ENUM_FMT:
                return enumFmt(static_cast<v4l2_fmtdesc*>(arg));
            case VIDIOC_ENUM_FRAMESIZES:
                return enumSizes(static_cast<v4l2_frmsizeenum*>(arg));
            case VIDIOC_ENUM_FRAMEINTERVALS:
                return enumIntervals(static_cast<v4l2_frmivalenum*>(arg));
            case VIDIOC_S_FMT:
                return setFmt(static_cast<v4l2_format*>(arg));
            case VIDIOC_G_PARM:
            case VIDIOC_S_PARM:
                return parm(request, static_cast<v4l2_streamparm*>(arg));
            case VIDIOC_QUERY_EXT_CTRL:
                return queryCtrl(static_cast<v4l2_query_ext_ctrl*>(arg));
            case VIDIOC_QUERYMENU:
                return queryMenu(static_cast<v4l2_querymenu*>(arg));
            case VIDIOC_G_EXT_CTRLS:
            case VIDIOC_S_EXT_CTRLS:
                return extCtrls(request, static_cast<v4l2_ext_controls*>(arg));
            case VIDIOC_REQBUFS:
                return reqbufs(static_cast<v4l2_requestbuffers*>(arg));
            case VIDIOC_QUERYBUF:
                return querybuf(static_cast<v4l2_buffer*>(arg));
            case VIDIOC_QBUF:
                return qbuf(static_cast<v4l2_buffer*>(arg));
            case VIDIOC_DQBUF:
                return dqbuf(static_cast<v4l2_buffer*>(arg));
            case VIDIOC_STREAMON:
                streaming = true;
                return 0;
            case VIDIOC_STREAMOFF:
                streaming = false;
                queued_.clear();
                done_.clear();
                drain();
                return 0;
            default:
                return ENOTTY;
        }
    }

    int querycap(v4l2_capability* c) {
        std::strncpy(reinterpret_cast<char*>(c->driver), "fakecam", sizeof c->driver);
        std::strncpy(reinterpret_cast<char*>(c->card), "Fake Camera", sizeof c->card);
        std::strncpy(reinterpret_cast<char*>(c->bus_info), "usb-0000:00:14.0-1",
                     sizeof c->bus_info);
        c->device_caps =
            (capture ? V4L2_CAP_VIDEO_CAPTURE : V4L2_CAP_META_CAPTURE) | V4L2_CAP_STREAMING;
        c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
        return 0;
    }
    int enumFmt(v4l2_fmtdesc* d) {
        if (d->index >= formats.size()) return EINVAL;
        d->pixelformat = formats[d->index].fourcc;
        std::strncpy(reinterpret_cast<char*>(d->description), "fake format", sizeof d->description);
        return 0;
    }
    int enumSizes(v4l2_frmsizeenum* s) {
        for (const FakeSizeRange& r : size_ranges) {
            if (r.fourcc != s->pixel_format) continue;
            if (s->index != 0) return EINVAL;
            s->type = r.type;
            s->stepwise = r.range;
            return 0;
        }
        for (const FakeFormat& f : formats) {
            if (f.fourcc != s->pixel_format) continue;
            if (s->index >= f.sizes.size()) return EINVAL;
            s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
            s->discrete.width = f.sizes[s->index].first;
            s->discrete.height = f.sizes[s->index].second;
            return 0;
        }
        return EINVAL;
    }
    // Intervals only at a size the format offers, as the kernel checks.
    int enumIntervals(v4l2_frmivalenum* iv) {
        bool offered = false;
        for (const FakeFormat& f : formats) {
            if (f.fourcc != iv->pixel_format) continue;
            for (const auto& [w, h] : f.sizes)
                offered = offered || (w == iv->width && h == iv->height);
        }
        if (!offered) return EINVAL;
        if (interval_range_type != 0) {
            if (iv->index != 0) return EINVAL;
            iv->type = interval_range_type;
            iv->stepwise = interval_range;
            return 0;
        }
        const std::vector<double>* list = &rates;
        for (const FakeSizeRates& r : size_rates) {
            if (r.width == iv->width && r.height == iv->height) list = &r.rates;
        }
        if (iv->index >= list->size()) return EINVAL;
        iv->type = V4L2_FRMIVAL_TYPE_DISCRETE;
        iv->discrete = {1000, static_cast<std::uint32_t>(std::lround((*list)[iv->index] * 1000))};
        return 0;
    }
    int setFmt(v4l2_format* f) {
        if (busy || !buffers_.empty()) return EBUSY;
        v4l2_pix_format& p = f->fmt.pix;
        const FakeFormat* chosen = &formats.front();  // drivers fall back to a format they have
        for (const FakeFormat& ff : formats) {
            if (ff.fourcc == p.pixelformat) chosen = &ff;
        }
        auto size = chosen->sizes.front();
        for (const auto& s : chosen->sizes) {
            if (s.first == p.width && s.second == p.height) size = s;
        }
        fourcc = p.pixelformat = chosen->fourcc;
        width = p.width = size.first;
        height = p.height = size.second;
        p.field = V4L2_FIELD_NONE;
        const bool yuyv = fourcc == V4L2_PIX_FMT_YUYV;
        bytesperline = p.bytesperline = yuyv ? width * 2 + line_padding : 0;
        sizeimage = p.sizeimage = yuyv ? bytesperline * height : width * height * 2;
        return 0;
    }
    int parm(unsigned long request, v4l2_streamparm* s) {
        if (request == VIDIOC_S_PARM) {
            const auto& t = s->parm.capture.timeperframe;
            const double want = t.numerator ? static_cast<double>(t.denominator) / t.numerator : 0;
            double best = rates.front();
            for (double r : rates) {
                if (std::abs(r - want) < std::abs(best - want)) best = r;
            }
            fps = best;
        }
        s->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
        s->parm.capture.timeperframe = {1000, static_cast<std::uint32_t>(std::lround(fps * 1000))};
        return 0;
    }
    FakeControl* control(std::uint32_t id) {
        for (FakeControl& c : controls) {
            if (c.id == id) return &c;
        }
        return nullptr;
    }
    int queryCtrl(v4l2_query_ext_ctrl* q) {
        constexpr std::uint32_t kNext = V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND;
        const bool next = (q->id & kNext) != 0;
        const std::uint32_t id = q->id & ~kNext;
        const FakeControl* found = nullptr;
        for (const FakeControl& c : controls) {
            if (next ? (c.id > id && (!found || c.id < found->id)) : c.id == id) found = &c;
        }
        if (found == nullptr) return EINVAL;
        *q = v4l2_query_ext_ctrl{};
        q->id = found->id;
        q->type = found->type;
        std::strncpy(q->name, found->name.c_str(), sizeof q->name - 1);
        q->minimum = found->minimum;
        q->maximum = found->maximum;
        q->step = static_cast<std::uint64_t>(found->step);
        q->default_value = found->default_value;
        q->flags = found->flags;
        return 0;
    }
    int queryMenu(v4l2_querymenu* m) {
        const FakeControl* c = control(m->id);
        if (c == nullptr || m->index >= c->menu.size() || c->menu[m->index].empty()) return EINVAL;
        std::strncpy(reinterpret_cast<char*>(m->name), c->menu[m->index].c_str(),
                     sizeof m->name - 1);
        return 0;
    }
    int extCtrls(unsigned long request, v4l2_ext_controls* list) {
        if (list->count != 1) return EINVAL;
        v4l2_ext_control& x = list->controls[0];
        FakeControl* c = control(x.id);
        if (c == nullptr || c->type == V4L2_CTRL_TYPE_CTRL_CLASS) return EINVAL;
        if (request == VIDIOC_G_EXT_CTRLS) {
            x.value = static_cast<std::int32_t>(c->value);
            return 0;
        }
        if ((c->flags & V4L2_CTRL_FLAG_INACTIVE) != 0) return EACCES;  // uvcvideo's answer
        if (x.value < c->minimum || x.value > c->maximum) return ERANGE;
        c->value = x.value;
        if (c->id == V4L2_CID_EXPOSURE_AUTO) {
            FakeControl* exposure = control(V4L2_CID_EXPOSURE_ABSOLUTE);
            if (x.value == V4L2_EXPOSURE_MANUAL) {
                exposure->flags &= ~V4L2_CTRL_FLAG_INACTIVE;
            } else {
                exposure->flags |= V4L2_CTRL_FLAG_INACTIVE;
            }
        }
        return 0;
    }
    int reqbufs(v4l2_requestbuffers* r) {
        if (busy) return EBUSY;
        if (r->memory != V4L2_MEMORY_MMAP) return EINVAL;
        if (mapped > 0 && r->count == 0) return EBUSY;
        r->count = std::min(r->count, max_buffers);
        buffers_.assign(r->count, std::vector<std::uint8_t>(sizeimage));
        return 0;
    }
    int querybuf(v4l2_buffer* b) {
        if (b->index >= buffers_.size()) return EINVAL;
        b->length = static_cast<std::uint32_t>(buffers_[b->index].size());
        b->m.offset = static_cast<std::uint32_t>(b->index * kOffsetStep);
        return 0;
    }
    int qbuf(v4l2_buffer* b) {
        if (b->index >= buffers_.size()) return EINVAL;
        for (std::uint32_t q : queued_) {
            if (q == b->index) return EINVAL;  // queued twice: a bug on our side
        }
        for (const Done& d : done_) {
            if (d.index == b->index) return EINVAL;
        }
        queued_.push_back(b->index);
        return 0;
    }
    int dqbuf(v4l2_buffer* b) {
        if (!streaming) return EINVAL;
        if (done_.empty()) return EAGAIN;
        const Done d = done_.front();
        done_.pop_front();
        if (done_.empty()) drain();
        b->index = d.index;
        b->bytesused = d.bytesused;
        b->flags = d.flags | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
        b->sequence = d.sequence;
        timespec ts{};
        clock_gettime(CLOCK_MONOTONIC, &ts);
        b->timestamp.tv_sec = ts.tv_sec;
        b->timestamp.tv_usec = ts.tv_nsec / 1000;
        return 0;
    }

    std::vector<std::vector<std::uint8_t>> buffers_;
    std::deque<std::uint32_t> queued_;
    std::deque<Done> done_;
    std::uint32_t sequence_ = 0;
};

}  // namespace facebox::testing
