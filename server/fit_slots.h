#pragma once

// Admission of fits: at most `max` streams, Fit calls and running jobs together (the daemon's
// max_concurrent_fits). A released slot first goes to a waiting job (the release callback).

#include <functional>
#include <mutex>

namespace scape::server {

class FitSlots {
 public:
  explicit FitSlots(int max) : max_(max) {}
  bool TryAcquire() {
    std::lock_guard<std::mutex> lock(mu_);
    if (in_use_ >= max_) return false;
    ++in_use_;
    return true;
  }
  void Release() {
    std::function<void()> callback;
    {
      std::lock_guard<std::mutex> lock(mu_);
      --in_use_;
      callback = on_release_;
    }
    if (callback) callback();
  }
  int in_use() const {
    std::lock_guard<std::mutex> lock(mu_);
    return in_use_;
  }
  int max() const { return max_; }
  void set_on_release(std::function<void()> callback) {
    std::lock_guard<std::mutex> lock(mu_);
    on_release_ = std::move(callback);
  }

 private:
  const int max_;
  mutable std::mutex mu_;
  int in_use_ = 0;
  std::function<void()> on_release_;
};

}  // namespace scape::server
