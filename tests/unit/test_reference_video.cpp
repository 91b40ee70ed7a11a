// Tests of a take's reference video (firmware-app/storage/reference_video), read back by the
// real ffprobe: codec, size, frame count, the timecode track, the duration; frames offered
// faster than they are encoded dropped and counted with the file still valid; the fragmented
// file readable without its trailer (a crash); a full disk reported, not thrown.
// FACEBOX_VIDEO_OUT=DIR keeps a copy of the first test's .mov there to look at.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "firmware-app/storage/io_error.hpp"
#include "firmware-app/storage/reference_video.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/tiny_fs.hpp"

namespace facebox {
namespace {

using namespace std::chrono_literals;
using testing::runCommand;
using testing::TempDir;

constexpr int kW = 1280;
constexpr int kH = 720;
constexpr std::int64_t kFrameNs = 1'000'000'000 / 30;

// A YUYV gradient with a bright bar that moves with `index`, so frames differ.
std::vector<std::uint8_t> gradient(int index, int w = kW, int h = kH) {
    std::vector<std::uint8_t> f(static_cast<std::size_t>(w) * h * 2);
    const int bar = (index * 16) % w;
    for (int y = 0; y < h; ++y) {
        std::uint8_t* row = f.data() + static_cast<std::size_t>(y) * w * 2;
        for (int x = 0; x < w; x += 2) {
            const bool lit = x >= bar && x < bar + 40;
            row[2 * x + 0] = static_cast<std::uint8_t>(lit ? 235 : 16 + (x * 200) / w);
            row[2 * x + 1] = static_cast<std::uint8_t>(16 + (y * 224) / h);  // U
            row[2 * x + 2] = static_cast<std::uint8_t>(lit ? 235 : 16 + ((x + 1) * 200) / w);
            row[2 * x + 3] = static_cast<std::uint8_t>(240 - (y * 224) / h);  // V
        }
    }
    return f;
}

FrameView viewOf(const std::vector<std::uint8_t>& bytes, int w = kW, int h = kH) {
    FrameView v;
    v.format = PixelFormat::Yuyv;
    v.width = w;
    v.height = h;
    v.plane[0] = bytes.data();
    v.stride[0] = w * 2;
    return v;
}

ReferenceVideoOptions options(const std::string& path) {
    ReferenceVideoOptions o;
    o.path = path;
    o.format = PixelFormat::Yuyv;
    o.width = kW;
    o.height = kH;
    o.out_width = 640;
    o.fps = 30.0;
    o.start = Timecode{10, 20, 30, 12, 0.25F, 30};
    o.quality = 80;
    return o;
}

// ffprobe's view of the file: {"streams": [...], "format": {...}}; null if it failed.
nlohmann::json probe(const std::string& path) {
    const auto r = runCommand(
        "ffprobe -v error -count_frames -show_streams -show_format -of json '" + path + "'");
    if (r.exit_code != 0) {
        ADD_FAILURE() << "ffprobe: exit " << r.exit_code << ": " << r.err;
        return nullptr;
    }
    if (!r.err.empty()) std::printf("ffprobe stderr: %s\n", r.err.c_str());
    return nlohmann::json::parse(r.out);
}

const nlohmann::json* streamOf(const nlohmann::json& j, const std::string& type) {
    for (const auto& s : j["streams"]) {
        if (s.value("codec_type", "") == type) return &s;
    }
    return nullptr;
}

std::string tag(const nlohmann::json& s, const std::string& key) {
    return s.contains("tags") ? s["tags"].value(key, "") : "";
}

// Offers `n` frames 1/30 s apart, retrying a refused one after a moment (so all are written),
// and returns how many offers were refused.
int offerAll(ReferenceVideo& video, int n, std::int64_t t0 = 5'000'000'000) {
    std::vector<std::vector<std::uint8_t>> frames;
    for (int i = 0; i < 8; ++i) frames.push_back(gradient(i));
    int refused = 0;
    for (int i = 0; i < n; ++i) {
        const FrameView v = viewOf(frames[static_cast<std::size_t>(i) % frames.size()]);
        while (!video.offer(v, t0 + i * kFrameNs)) {
            ++refused;
            std::this_thread::sleep_for(2ms);
        }
    }
    return refused;
}

void expectValidVideo(const std::string& path, int frames, const std::string& timecode,
                      double duration_s) {
    const nlohmann::json j = probe(path);
    ASSERT_FALSE(j.is_null());
    const nlohmann::json* v = streamOf(j, "video");
    ASSERT_NE(v, nullptr) << j.dump(2);
    EXPECT_EQ((*v)["codec_name"], "mjpeg");
    EXPECT_EQ((*v)["width"], 640);
    EXPECT_EQ((*v)["height"], 360);
    EXPECT_NEAR(std::stoi((*v)["nb_read_frames"].get<std::string>()), frames, 1);
    // The timecode track (a "data" stream, tmcd), and the video stream's tag that points at it.
    const nlohmann::json* tc = streamOf(j, "data");
    ASSERT_NE(tc, nullptr) << j.dump(2);
    EXPECT_EQ((*tc)["codec_tag_string"], "tmcd");
    EXPECT_EQ(tag(*tc, "timecode"), timecode);
    EXPECT_EQ(tag(*v, "timecode"), timecode);
    EXPECT_NEAR(std::stod(j["format"]["duration"].get<std::string>()), duration_s, 0.05);
}

TEST(ReferenceVideo, FfprobeReadsCodecSizeFramesTimecodeAndDuration) {
    TempDir dir("refvideo");
    const std::string path = dir / "take.mov";
    ReferenceVideo video(options(path));
    EXPECT_EQ(video.outWidth(), 640);
    EXPECT_EQ(video.outHeight(), 360);
    const int refused = offerAll(video, 90);
    const ReferenceVideoStats s = video.close();
    EXPECT_FALSE(s.failed) << s.error;
    EXPECT_EQ(s.written, 90U);
    EXPECT_EQ(s.offered, 90U + static_cast<unsigned>(refused));
    EXPECT_EQ(s.dropped, static_cast<unsigned>(refused));
    EXPECT_EQ(s.bytes, std::filesystem::file_size(path));
    // close() again: the same answer, nothing done twice.
    const ReferenceVideoStats again = video.close();
    EXPECT_EQ(again.written, s.written);
    EXPECT_EQ(again.bytes, s.bytes);
    expectValidVideo(path, 90, "10:20:30:12", 3.0);
    if (const char* out = std::getenv("FACEBOX_VIDEO_OUT")) {
        std::filesystem::copy_file(path, std::filesystem::path(out) / "reference_video.mov",
                                   std::filesystem::copy_options::overwrite_existing);
    }
    std::printf("90 frames, %zu bytes (%.1f KB a frame), %d offers refused\n",
                static_cast<std::size_t>(s.bytes), s.bytes / 90.0 / 1024.0, refused);
}

TEST(ReferenceVideo, NormalMoovAtCloseReadsTheSame) {
    TempDir dir("refvideo_moov");
    const std::string path = dir / "take.mov";
    ReferenceVideoOptions o = options(path);
    o.fragmented = false;
    o.start = Timecode{23, 59, 59, 29, 0.0F, 30};
    ReferenceVideo video(o);
    offerAll(video, 45);
    EXPECT_FALSE(video.close().failed);
    expectValidVideo(path, 45, "23:59:59:29", 1.5);
}

// A take's video: the header waits for the first frame, whose timecode (the CSV's first row)
// the timecode track starts at; a video no frame reached is still readable.
TEST(ReferenceVideo, StartsAtTheFirstFramesTimecode) {
    TempDir dir("refvideo_first");
    const std::string path = dir / "take.mov";
    ReferenceVideoOptions o = options(path);
    o.start_from_first_frame = true;
    ReferenceVideo video(o);
    const auto frame = gradient(0);
    for (int i = 0; i < 30; ++i) {
        const Timecode tc = timecodeOfDay((12LL * 3600 + 2) * 1'000'000'000LL + i * kFrameNs, 30);
        while (!video.offer(viewOf(frame), 5'000'000'000 + i * kFrameNs, tc)) {
            std::this_thread::sleep_for(2ms);
        }
    }
    EXPECT_FALSE(video.close().failed);
    expectValidVideo(path, 30, "12:00:02:00", 1.0);

    const std::string empty = dir / "empty.mov";
    ReferenceVideoOptions e = options(empty);
    e.start_from_first_frame = true;
    ReferenceVideo none(e);
    const ReferenceVideoStats s = none.close();
    EXPECT_FALSE(s.failed) << s.error;
    EXPECT_EQ(s.written, 0U);
    EXPECT_GT(std::filesystem::file_size(empty), 0U);
}

// The timecode counts at its own rate (here 24) whatever the camera's (here 60).
TEST(ReferenceVideo, TimecodeAtItsOwnRate) {
    TempDir dir("refvideo_tc24");
    const std::string path = dir / "take.mov";
    ReferenceVideoOptions o = options(path);
    o.fps = 60.0;
    o.start = Timecode{1, 0, 0, 23, 0.0F, 24};
    ReferenceVideo video(o);
    std::vector<std::uint8_t> f = gradient(0);
    for (int i = 0; i < 60; ++i) {
        while (!video.offer(viewOf(f), i * (1'000'000'000LL / 60)))
            std::this_thread::sleep_for(2ms);
    }
    EXPECT_FALSE(video.close().failed);
    const nlohmann::json j = probe(path);
    ASSERT_FALSE(j.is_null());
    const nlohmann::json* v = streamOf(j, "video");
    ASSERT_NE(v, nullptr);
    EXPECT_EQ(tag(*v, "timecode"), "01:00:00:23");
    EXPECT_EQ((*v)["r_frame_rate"], "60/1");
    EXPECT_NEAR(std::stod(j["format"]["duration"].get<std::string>()), 1.0, 0.05);
}

// Frames offered faster than the (slowed) encoder takes them: dropped and counted, the frames
// written are readable, and the timeline keeps its length (drops are gaps, not a speed-up).
TEST(ReferenceVideo, DropsWhenTheEncoderFallsBehind) {
    TempDir dir("refvideo_drops");
    const std::string path = dir / "take.mov";
    ReferenceVideoOptions o = options(path);
    o.slots = 1;
    o.before_encode = [] { std::this_thread::sleep_for(20ms); };
    ReferenceVideo video(o);
    std::vector<std::uint8_t> f = gradient(3);
    int accepted = 0;
    const std::int64_t t0 = 1'000'000'000;
    for (int i = 0; i < 90; ++i) {
        accepted += video.offer(viewOf(f), t0 + i * kFrameNs) ? 1 : 0;
        std::this_thread::sleep_for(2ms);  // 500 offers a second against ~50 encodes
    }
    // The last frame for sure, so the timeline's end is known.
    while (!video.offer(viewOf(f), t0 + 90 * kFrameNs)) std::this_thread::sleep_for(2ms);
    ++accepted;
    const ReferenceVideoStats s = video.close();
    EXPECT_FALSE(s.failed) << s.error;
    EXPECT_GT(s.dropped, 30U);
    EXPECT_EQ(s.written, static_cast<std::uint64_t>(accepted));
    EXPECT_EQ(s.written + s.dropped, s.offered);
    const nlohmann::json j = probe(path);
    ASSERT_FALSE(j.is_null());
    const nlohmann::json* v = streamOf(j, "video");
    ASSERT_NE(v, nullptr);
    EXPECT_NEAR(std::stoi((*v)["nb_read_frames"].get<std::string>()), accepted, 1);
    // 91 frame times: the first frame's start to the last one's end.
    EXPECT_NEAR(std::stod(j["format"]["duration"].get<std::string>()), 91.0 / 30.0, 0.05);
    std::printf(
        "offered %llu, written %llu, dropped %llu\n", static_cast<unsigned long long>(s.offered),
        static_cast<unsigned long long>(s.written), static_cast<unsigned long long>(s.dropped));
}

TEST(ReferenceVideo, WrongFrameSizeIsDroppedNotWritten) {
    TempDir dir("refvideo_size");
    ReferenceVideo video(options(dir / "take.mov"));
    std::vector<std::uint8_t> small = gradient(0, 640, 480);
    EXPECT_FALSE(video.offer(viewOf(small, 640, 480), 0));
    const ReferenceVideoStats s = video.close();
    EXPECT_EQ(s.dropped, 1U);
    EXPECT_EQ(s.written, 0U);
    EXPECT_FALSE(video.offer(viewOf(small, 640, 480), 1));  // after close: ignored
    EXPECT_EQ(video.stats().offered, 1U);
}

TEST(ReferenceVideo, BadOptionsAndUnwritablePathThrowAtOpen) {
    TempDir dir("refvideo_bad");
    ReferenceVideoOptions o = options(dir / "take.mov");
    o.out_width = 641;
    EXPECT_THROW(ReferenceVideo{o}, Error);
    o = options(dir / "no/such/dir/take.mov");
    try {
        ReferenceVideo video(o);
        ADD_FAILURE() << "opened a file in a missing directory";
    } catch (const IoError& e) {
        EXPECT_EQ(e.code(), ENOENT);
    }
}

// A crash mid-take: a child process records 2 s and is killed before close(). The fragments
// it synced are a readable video with the timecode.
TEST(ReferenceVideo, FragmentedFileSurvivesAKill) {
    TempDir dir("refvideo_kill");
    const std::string path = dir / "take.mov";
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        auto* video = new ReferenceVideo(options(path));  // never closed
        std::vector<std::uint8_t> f = gradient(1);
        for (int i = 0; i < 60; ++i) {
            video->offer(viewOf(f), i * kFrameNs);
            std::this_thread::sleep_for(33ms);
        }
        std::this_thread::sleep_for(300ms);  // the last fragment's sync
        ::kill(::getpid(), SIGKILL);
    }
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
    const nlohmann::json j = probe(path);
    ASSERT_FALSE(j.is_null());
    const nlohmann::json* v = streamOf(j, "video");
    ASSERT_NE(v, nullptr) << j.dump(2);
    const int frames = std::stoi((*v)["nb_read_frames"].get<std::string>());
    EXPECT_GE(frames, 40);  // all but the last fragment (0.5 s) at most
    EXPECT_LE(frames, 60);
    EXPECT_EQ(tag(*v, "timecode"), "10:20:30:12");
    std::printf("after SIGKILL: %d of 60 frames readable\n", frames);
}

// A disk that fills mid-take: failed() with ENOSPC, no exception, the offers keep returning.
TEST(ReferenceVideo, FullDiskFailsTheVideoNotThePipeline) {
    TempDir dir("refvideo_full");
    const std::string mount = dir / "disk";
    const std::string why = testing::mountTinyTmpfs(mount, 1024);
    if (!why.empty()) GTEST_SKIP() << why;
    ReferenceVideo video(options(mount + "/take.mov"));
    std::vector<std::uint8_t> f = gradient(2);
    for (int i = 0; i < 120 && !video.failed(); ++i) {
        // A new picture each time so each JPEG is full size.
        f = gradient(i);
        while (!video.offer(viewOf(f), i * kFrameNs) && !video.failed()) {
            std::this_thread::sleep_for(2ms);
        }
    }
    for (int i = 0; i < 5; ++i) video.offer(viewOf(f), (200 + i) * kFrameNs);
    const ReferenceVideoStats s = video.close();
    EXPECT_TRUE(s.failed);
    EXPECT_EQ(s.error_code, ENOSPC) << s.error;
    EXPECT_NE(s.error.find("No space left"), std::string::npos) << s.error;
    EXPECT_GT(s.written, 0U);
    EXPECT_GE(s.dropped, 5U);
    std::printf("disk full after %llu frames: %s\n", static_cast<unsigned long long>(s.written),
                s.error.c_str());
}

}  // namespace
}  // namespace facebox
