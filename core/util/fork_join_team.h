#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"

namespace scape {

// A fork-join team: a fixed set of threads that stay up between batches, each batch run by all of
// them at once and joined before Run returns. Because the threads last, what a thread keeps for
// itself (the synthesizer's and the evaluator's thread_local scratch, with the synthesizer's terms
// of the last body) lasts from one batch of evaluations to the next: the particle search runs a
// batch per layer, the local refinement one per step.
class ForkJoinTeam {
 public:
  // `threads` >= 1 in all, the caller's included: threads − 1 are started.
  explicit ForkJoinTeam(int threads);
  ~ForkJoinTeam();
  ForkJoinTeam(const ForkJoinTeam&) = delete;
  ForkJoinTeam& operator=(const ForkJoinTeam&) = delete;

  // The team's threads, the caller's included.
  int size() const { return static_cast<int>(workers_.size()) + 1; }

  // Calls fn(w) for every w in [0, n) at once: w = 0 on the calling thread, w ≥ 1 on the team's
  // threads (always the same thread for the same w); returns when every call has returned. n is
  // clamped to [1, size()]. One caller at a time.
  void Run(int n, const std::function<void(int)>& fn);

 private:
  void Loop(int worker);

  std::mutex mu_;
  std::condition_variable start_, done_;
  const std::function<void(int)>* fn_ = nullptr;
  int n_ = 0;        // workers taking part in the current batch
  int running_ = 0;  // of those on the team's threads, still running
  uint64_t batch_ = 0;
  bool quit_ = false;
  std::vector<std::thread> workers_;
};

// The team a call with `threads` evaluating threads runs on: `given`, or one started in `own` when
// `given` is null. InvalidArgument, its message led by `who`, when `given` has fewer threads.
absl::StatusOr<ForkJoinTeam*> TeamFor(ForkJoinTeam* given, int threads,
                                      std::optional<ForkJoinTeam>* own, const char* who);

}  // namespace scape
