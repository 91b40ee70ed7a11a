// `facebox run` on a terminal (or --print): the strongest weights of each frame on stdout,
// from a queue of its own on a thread of its own ("fb-print"), so a slow terminal drops its
// oldest frames instead of slowing the pipeline.
#pragma once

#include <atomic>
#include <memory>
#include <thread>

#include "firmware-app/daemon/channels.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

class Printer {
  public:
    Printer(const Layout& layout, int every);
    ~Printer();
    Printer(const Printer&) = delete;
    Printer& operator=(const Printer&) = delete;

    [[nodiscard]] const std::shared_ptr<DropOldestQueue<FrameResult>>& queue() const { return queue_; }
    void start();
    void requestStop();  // what is queued is still printed
    void join();

  private:
    void loop();

    const Layout& layout_;
    int every_;
    std::shared_ptr<DropOldestQueue<FrameResult>> queue_;
    std::atomic<bool> stopping_{false};
    std::thread thread_;
};

}  // namespace facebox
