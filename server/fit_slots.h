#pragma once

// Admission of fits: at most `max` streams, Fit calls and running jobs together (the daemon's
// max_concurrent_fits). A released slot first goes to a waiting job (the release callback).

#include <functional>
#include <mutex>

namespace scape::server {

class FitSlots {
 public:
  // At most `max` (>= 1) slots are held at once.
  explicit FitSlots(int max) : max_(max) {}
  // Takes a slot: false, holding nothing, when `max` are held.
  bool TryAcquire() {
    std::lock_guard<std::mutex> lock(mu_);
    if (in_use_ >= max_) return false;
    ++in_use_;
    return true;
  }
  // Gives back a slot taken by TryAcquire, then calls the release callback (outside the lock, so
  // that it may take the slot again).
  void Release() {
    std::function<void()> callback;
    {
      std::lock_guard<std::mutex> lock(mu_);
      --in_use_;
      callback = on_release_;
    }
    if (callback) callback();
  }
  // Slots held now.
  int in_use() const {
    std::lock_guard<std::mutex> lock(mu_);
    return in_use_;
  }
  int max() const { return max_; }
  // What Release calls after every release (may be empty).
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
