#include "core/util/fork_join_team.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace scape {

ForkJoinTeam::ForkJoinTeam(int threads) {
  for (int w = 1; w < threads; ++w) workers_.emplace_back([this, w] { Loop(w); });
}

ForkJoinTeam::~ForkJoinTeam() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    quit_ = true;
  }
  start_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ForkJoinTeam::Run(int n, const std::function<void(int)>& fn) {
  n = std::clamp(n, 1, size());
  if (n == 1) {
    fn(0);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    fn_ = &fn;
    n_ = n;
    running_ = n - 1;
    ++batch_;
  }
  start_.notify_all();
  fn(0);
  std::unique_lock<std::mutex> lock(mu_);
  done_.wait(lock, [this] { return running_ == 0; });
  fn_ = nullptr;
}

void ForkJoinTeam::Loop(int worker) {
  uint64_t seen = 0;
  for (;;) {
    const std::function<void(int)>* fn = nullptr;
    {
      std::unique_lock<std::mutex> lock(mu_);
      start_.wait(lock, [&] { return quit_ || batch_ != seen; });
      if (quit_) return;
      seen = batch_;
      if (worker < n_) fn = fn_;
    }
    if (fn == nullptr) continue;
    (*fn)(worker);
    std::lock_guard<std::mutex> lock(mu_);
    if (--running_ == 0) done_.notify_one();
  }
}

absl::StatusOr<ForkJoinTeam*> TeamFor(ForkJoinTeam* given, int threads,
                                      std::optional<ForkJoinTeam>* own, const char* who) {
  if (given == nullptr) return &own->emplace(threads);
  if (given->size() < threads)
    return absl::InvalidArgumentError(
        absl::StrCat(who, ": a team of ", given->size(), " threads for ", threads, " threads"));
  return given;
}

}  // namespace scape
