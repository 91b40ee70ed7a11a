// The daemon's thread hand-offs (firmware-app/daemon/channels.hpp): latest-wins mailbox and the
// bounded drop-oldest queue.
#include "firmware-app/daemon/channels.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace facebox {
namespace {

using std::chrono::milliseconds;

TEST(LatestMailbox, KeepsOnlyTheNewestAndCountsReplaced) {
    LatestMailbox<int> box;
    box.put(1);
    box.put(2);
    box.put(3);
    int v = 0;
    ASSERT_TRUE(box.take(v, milliseconds(0)));
    EXPECT_EQ(v, 3);
    EXPECT_EQ(box.replaced(), 2U);
    EXPECT_EQ(box.puts(), 3U);
    EXPECT_FALSE(box.take(v, milliseconds(1))) << "empty after take";
}

TEST(LatestMailbox, DestroysReplacedValuesAndClearDropsTheSlot) {
    auto a = std::make_shared<int>(1);
    std::weak_ptr<int> wa = a;
    LatestMailbox<std::shared_ptr<int>> box;
    box.put(std::move(a));
    box.put(std::make_shared<int>(2));
    EXPECT_TRUE(wa.expired()) << "a replaced frame's buffer is given back at once";
    box.clear();
    std::shared_ptr<int> out;
    EXPECT_FALSE(box.take(out, milliseconds(0)));
}

TEST(LatestMailbox, TakeWakesOnPutAndOnClose) {
    LatestMailbox<int> box;
    std::thread producer([&] {
        std::this_thread::sleep_for(milliseconds(20));
        box.put(7);
    });
    int v = 0;
    EXPECT_TRUE(box.take(v, milliseconds(2000)));
    EXPECT_EQ(v, 7);
    producer.join();
    std::thread closer([&] {
        std::this_thread::sleep_for(milliseconds(20));
        box.close();
    });
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_FALSE(box.take(v, milliseconds(5000)));
    EXPECT_LT(std::chrono::steady_clock::now() - t0, milliseconds(2000));
    closer.join();
    box.put(8);
    EXPECT_FALSE(box.take(v, milliseconds(0))) << "puts after close are ignored";
}

TEST(DropOldestQueue, DropsTheOldestWhenFullAndKeepsOrder) {
    DropOldestQueue<int> q(3, 0);
    for (int i = 1; i <= 5; ++i) q.push(i);
    EXPECT_EQ(q.size(), 3U);
    EXPECT_EQ(q.dropped(), 2U);
    EXPECT_EQ(q.pushed(), 5U);
    std::vector<int> got;
    int v = 0;
    while (q.pop(v, milliseconds(0))) got.push_back(v);
    EXPECT_EQ(got, (std::vector<int>{3, 4, 5}));
}

TEST(DropOldestQueue, PopSwapsSoBuffersKeepTheirCapacity) {
    const std::vector<float> prototype(64, 0.0F);
    DropOldestQueue<std::vector<float>> q(
        1, prototype);  // one slot: the swapped-in buffer is the next one written
    std::vector<float> consumer(64, 0.0F);
    const float* consumer_data = consumer.data();
    std::vector<float> frame(64, 1.0F);
    q.push(frame);
    ASSERT_TRUE(q.pop(consumer, milliseconds(0)));
    EXPECT_EQ(consumer[0], 1.0F);
    EXPECT_NE(consumer.data(), consumer_data) << "swapped, not copied";
    // The consumer's old buffer is now in the ring: pushing reuses it, no reallocation.
    frame.assign(64, 2.0F);
    q.push(frame);
    std::vector<float> again(64, 0.0F);
    ASSERT_TRUE(q.pop(again, milliseconds(0)));
    EXPECT_EQ(again.data(), consumer_data);
    EXPECT_EQ(again[0], 2.0F);
}

TEST(DropOldestQueue, CloseHandsOutWhatIsLeftThenStops) {
    DropOldestQueue<int> q(4, 0);
    q.push(1);
    q.push(2);
    q.close();
    q.push(3);
    int v = 0;
    EXPECT_TRUE(q.pop(v, milliseconds(0)));
    EXPECT_TRUE(q.pop(v, milliseconds(0)));
    EXPECT_EQ(v, 2);
    EXPECT_FALSE(q.pop(v, milliseconds(100)));
}

TEST(DropOldestQueue, AStalledConsumerNeverBlocksTheProducer) {
    DropOldestQueue<std::vector<float>> q(4, std::vector<float>(256));
    std::vector<float> frame(256, 1.0F);
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < 100000; ++i) q.push(frame);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
    EXPECT_EQ(q.dropped(), 100000U - 4U);
}

}  // namespace
}  // namespace facebox
