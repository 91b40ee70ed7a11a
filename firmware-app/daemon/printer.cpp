// The weights on a terminal (see printer.hpp).
#include "firmware-app/daemon/printer.hpp"

#include <pthread.h>

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <numeric>
#include <vector>

namespace facebox {
namespace {

constexpr std::size_t kPrintQueueFrames = 8;

void printFrame(const Layout& layout, const FrameResult& r, std::vector<int>& order) {
    std::iota(order.begin(), order.end(), 0);
    const auto top = std::min<std::size_t>(5, order.size());
    std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(top), order.end(),
                      [&](int a, int b) { return r.weights[a] > r.weights[b]; });
    std::printf("frame %6" PRIu64 "  t %8.3f s  lost %2d |", r.frame,
                static_cast<double>(r.timestamp_ns) * 1e-9, r.lost);
    for (std::size_t k = 0; k < top; ++k) {
        const int i = order[k];
        if (r.weights[i] < 0.02F) break;
        std::printf("  %s %.2f", layout.blendshapes[i].name.c_str(), r.weights[i]);
    }
    std::printf("\n");
    std::fflush(stdout);
}

}  // namespace

Printer::Printer(const Layout& layout, int every)
    : layout_(layout),
      every_(std::max(1, every)),
      queue_(std::make_shared<DropOldestQueue<FrameResult>>(kPrintQueueFrames, makeFrameResult(layout))) {}

Printer::~Printer() {
    requestStop();
    join();
}

void Printer::start() {
    thread_ = std::thread([this] {
        pthread_setname_np(pthread_self(), "fb-print");
        loop();
    });
}

void Printer::requestStop() {
    stopping_ = true;
    queue_->close();  // wakes the pop; what is queued is still handed out
}

void Printer::join() {
    if (thread_.joinable()) thread_.join();
}

void Printer::loop() {
    FrameResult frame = makeFrameResult(layout_);
    std::vector<int> order(layout_.blendshapes.size());
    std::uint64_t n = 0;
    for (;;) {
        // Woken by each result, and by close() when stopping (after which what is left in the
        // queue still comes out, then pop() says false).
        if (!queue_->pop(frame, std::chrono::milliseconds(1000))) {
            if (stopping_) break;
            continue;
        }
        if (n++ % static_cast<std::uint64_t>(every_) == 0) printFrame(layout_, frame, order);
    }
}

}  // namespace facebox
