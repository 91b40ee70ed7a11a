// ReferenceVideo::offer() on the pipeline thread allocates nothing, whether the frame is
// queued or dropped (tests/support/alloc_counter.hpp counts the calling thread only; the
// video thread encodes and allocates meanwhile). Own binary: the allocator is interposed.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>
#include <vector>

#include "firmware-app/storage/reference_video.hpp"
#include "tests/support/alloc_counter.hpp"

namespace facebox {
namespace {

TEST(ReferenceVideoHotPath, OfferAllocatesNothing) {
#ifndef FACEBOX_ALLOC_COUNTING
    GTEST_SKIP() << "AddressSanitizer owns the allocator";
#else
    const auto path = std::filesystem::temp_directory_path() /
                      ("facebox_refvideo_alloc_" + std::to_string(::getpid()) + ".mov");
    ReferenceVideoOptions o;
    o.path = path.string();
    o.width = 1280;
    o.height = 720;
    o.start = Timecode{1, 2, 3, 4, 0.0F, 30};
    o.slots = 2;
    std::vector<std::uint8_t> bytes(1280U * 720U * 2U, 128);
    FrameView v;
    v.width = 1280;
    v.height = 720;
    v.plane[0] = bytes.data();
    v.stride[0] = 1280 * 2;
    {  // the counter sees an allocation on this thread
        testing::AllocationCount count;
        void* p = std::malloc(64);
        asm volatile("" : : "r"(p) : "memory");
        std::free(p);
        ASSERT_EQ(count.count(), 1);
    }
    ReferenceVideo video(o);
    video.offer(v, 0);  // warm-up, outside the count
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    long allocations = 0;
    int accepted = 0;
    {
        testing::AllocationCount count;
        for (int i = 1; i <= 200; ++i) accepted += video.offer(v, i * 33'333'333LL) ? 1 : 0;
        allocations = count.count();
    }
    const ReferenceVideoStats s = video.close();
    std::filesystem::remove(path);
    EXPECT_EQ(allocations, 0);
    EXPECT_GT(accepted, 0);
    EXPECT_GT(s.dropped, 0U);  // both paths were taken: 200 offers at once outrun 2 slots
#endif
}

}  // namespace
}  // namespace facebox
