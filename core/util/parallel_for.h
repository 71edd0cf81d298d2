#pragma once

// A loop over [0, n) shared by threads that take the next index as they finish one: for batches
// of independent items whose costs differ (meshes, left-out samples), where ForkJoinTeam's fixed
// share per thread would wait on the slowest.

#include <algorithm>
#include <atomic>
#include <functional>
#include <thread>
#include <vector>

namespace scape {

// Calls f(i) once for every i in [0, n), on `threads` threads (the caller's included, >= 1; at
// most n are used); returns when every call has returned. f must be safe to call concurrently.
inline void ParallelFor(int n, int threads, const std::function<void(int)>& f) {
  std::atomic<int> next{0};
  const auto work = [&] {
    for (int i; (i = next++) < n;) f(i);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min(threads, n); ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
}

}  // namespace scape
