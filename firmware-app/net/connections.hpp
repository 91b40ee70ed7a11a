// Open TCP connections as http.max_clients and http.max_clients_per_address count them. The
// HTTP server takes a ConnectionSlot for each accepted connection; the slot moves with the
// socket into the WebSocket or MJPEG stream it may become, so a connection is counted once
// whatever it turns into, and uncounted when it closes. A slot shares ownership of its table:
// sessions destroyed while the io_context goes (in any order) still find it. Loop thread
// only, except total(), which stats() reads from anywhere.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>

namespace facebox::net {

class ConnectionTable {
  public:
    [[nodiscard]] int total() const { return total_.load(); }
    [[nodiscard]] int from(const std::string& address) const {
        const auto it = by_address_.find(address);
        return it == by_address_.end() ? 0 : it->second;
    }

  private:
    friend class ConnectionSlot;
    std::unordered_map<std::string, int> by_address_;
    std::atomic<int> total_{0};
};

class ConnectionSlot {
  public:
    ConnectionSlot(std::shared_ptr<ConnectionTable> table, std::string address)
        : table_(std::move(table)), address_(std::move(address)) {
        ++table_->by_address_[address_];
        ++table_->total_;
    }
    ~ConnectionSlot() {
        if (auto it = table_->by_address_.find(address_); it != table_->by_address_.end()) {
            if (--it->second <= 0) table_->by_address_.erase(it);
        }
        --table_->total_;
    }
    ConnectionSlot(const ConnectionSlot&) = delete;
    ConnectionSlot& operator=(const ConnectionSlot&) = delete;

  private:
    std::shared_ptr<ConnectionTable> table_;
    std::string address_;
};

}  // namespace facebox::net
