// feeder: plays raw YUYV frames into a v4l2loopback device, looping, at a fixed rate.
//
//   feeder DEVICE FILE [WIDTH HEIGHT FPS]      (default 1280 720 30)
//
// The whole FILE (frames back to back, WIDTH*HEIGHT*2 bytes each, as `facebox synth` and
// `v4l2-ctl --stream-to` write them) is read into memory first, so the pace never depends on
// the file system (9p under emulation is slow). Then, in this one process (v4l2loopback frees
// its buffers when the last fd closes, so the process that sets the format must be the one
// that streams): open DEVICE O_RDWR, VIDIOC_S_FMT on V4L2_BUF_TYPE_VIDEO_OUTPUT (YUYV,
// WIDTH x HEIGHT), VIDIOC_S_PARM with 1/FPS, then one write() per frame every 1/FPS s on
// CLOCK_MONOTONIC deadlines (a late frame resets the schedule rather than bursting). Frame k
// written is file frame k % count, so a reader's buffer sequence s shows file frame
// (s + constant) % count. Prints "feeder: streaming ..." on stderr once the first frame is
// written, then a line every 10 s; SIGTERM/SIGINT stop it (exit 0), printing the frame count.
//
// Built static by tests/vm/modules.sh (gcc -static) and put into the VM's /usr/bin.
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) {
    (void)sig;
    stop_requested = 1;
}

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

int main(int argc, char** argv) {
    if (argc != 3 && argc != 6) {
        fprintf(stderr, "usage: %s DEVICE FILE [WIDTH HEIGHT FPS]\n", argv[0]);
        return 2;
    }
    const char* device = argv[1];
    const char* path = argv[2];
    const int width = argc == 6 ? atoi(argv[3]) : 1280;
    const int height = argc == 6 ? atoi(argv[4]) : 720;
    const int fps = argc == 6 ? atoi(argv[5]) : 30;
    if (width <= 0 || height <= 0 || (width & 1) || fps <= 0) {
        fprintf(stderr, "feeder: bad size or rate\n");
        return 2;
    }
    const size_t frame_bytes = (size_t)width * (size_t)height * 2;

    int in = open(path, O_RDONLY);
    struct stat st;
    if (in < 0 || fstat(in, &st) != 0) {
        fprintf(stderr, "feeder: %s: %s\n", path, strerror(errno));
        return 1;
    }
    const size_t count = (size_t)st.st_size / frame_bytes;
    if (count == 0 || (size_t)st.st_size % frame_bytes != 0) {
        fprintf(stderr, "feeder: %s: %lld bytes is not a whole number of %dx%d YUYV frames\n", path,
                (long long)st.st_size, width, height);
        return 1;
    }
    uint8_t* frames = malloc((size_t)st.st_size);
    if (frames == NULL) {
        fprintf(stderr, "feeder: no memory for %zu frames\n", count);
        return 1;
    }
    const int64_t t_load = now_ns();
    size_t have = 0;
    while (have < (size_t)st.st_size) {
        ssize_t n = read(in, frames + have, (size_t)st.st_size - have);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            fprintf(stderr, "feeder: reading %s: %s\n", path, n < 0 ? strerror(errno) : "short file");
            return 1;
        }
        have += (size_t)n;
    }
    close(in);
    fprintf(stderr, "feeder: loaded %zu frames (%zu MiB) in %.1f s\n", count,
            (size_t)st.st_size >> 20, (double)(now_ns() - t_load) / 1e9);

    int fd = open(device, O_RDWR);
    if (fd < 0) {
        fprintf(stderr, "feeder: %s: %s\n", device, strerror(errno));
        return 1;
    }
    struct v4l2_format fmt;
    memset(&fmt, 0, sizeof fmt);
    fmt.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    fmt.fmt.pix.width = (uint32_t)width;
    fmt.fmt.pix.height = (uint32_t)height;
    fmt.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    fmt.fmt.pix.bytesperline = (uint32_t)width * 2;
    fmt.fmt.pix.sizeimage = (uint32_t)frame_bytes;
    fmt.fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
    if (ioctl(fd, VIDIOC_S_FMT, &fmt) != 0) {
        fprintf(stderr, "feeder: VIDIOC_S_FMT %dx%d YUYV on %s: %s\n", width, height, device,
                strerror(errno));
        return 1;
    }
    if (fmt.fmt.pix.width != (uint32_t)width || fmt.fmt.pix.height != (uint32_t)height ||
        fmt.fmt.pix.pixelformat != V4L2_PIX_FMT_YUYV) {
        fprintf(stderr, "feeder: %s took %ux%u instead of %dx%d YUYV\n", device, fmt.fmt.pix.width,
                fmt.fmt.pix.height, width, height);
        return 1;
    }
    struct v4l2_streamparm parm;
    memset(&parm, 0, sizeof parm);
    parm.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    parm.parm.output.timeperframe.numerator = 1;
    parm.parm.output.timeperframe.denominator = (uint32_t)fps;
    if (ioctl(fd, VIDIOC_S_PARM, &parm) != 0) {
        fprintf(stderr, "feeder: note: VIDIOC_S_PARM 1/%d: %s\n", fps, strerror(errno));
    }

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    const int64_t period = 1000000000LL / fps;
    int64_t next = now_ns();
    int64_t last_report = next;
    uint64_t written = 0, late = 0;
    while (!stop_requested) {
        const uint8_t* frame = frames + (written % count) * frame_bytes;
        ssize_t n = write(fd, frame, frame_bytes);
        if (n < 0 && errno == EINTR) continue;
        if (n != (ssize_t)frame_bytes) {
            fprintf(stderr, "feeder: write to %s: %s\n", device,
                    n < 0 ? strerror(errno) : "short write");
            return 1;
        }
        if (written == 0) {
            fprintf(stderr, "feeder: streaming %s %dx%d YUYV @ %d fps, %zu frames looping\n", device,
                    width, height, fps, count);
        }
        ++written;
        next += period;
        const int64_t t = now_ns();
        if (t > next + period) {  // more than a frame late: start the schedule again from now
            ++late;
            next = t;
        } else {
            struct timespec ts = {(time_t)(next / 1000000000LL), (long)(next % 1000000000LL)};
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR &&
                   !stop_requested) {
            }
        }
        if (t - last_report >= 10 * 1000000000LL) {
            fprintf(stderr, "feeder: %llu frames written (%llu late)\n", (unsigned long long)written,
                    (unsigned long long)late);
            last_report = t;
        }
    }
    fprintf(stderr, "feeder: stopped after %llu frames (%llu late)\n", (unsigned long long)written,
            (unsigned long long)late);
    close(fd);
    free(frames);
    return 0;
}
