#pragma once

// A strand executor: a fixed set of threads running tasks posted to strands. The tasks of one
// strand run one at a time, in the order they were posted (a session's frames, which tracking needs
// in order); different strands run in parallel; a strand with more work goes to the back of the
// queue after each task, so busy strands share the threads round robin. Fits run here, never on
// gRPC's threads.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace scape::server {

class StrandExecutor {
 public:
  class Strand;

  // Starts `threads` threads (fewer than 1 count as 1); `name` says what they run ("fit", "prep").
  StrandExecutor(int threads, std::string name);
  // Stop() and join.
  ~StrandExecutor();
  StrandExecutor(const StrandExecutor&) = delete;
  StrandExecutor& operator=(const StrandExecutor&) = delete;

  // A new strand on this executor; it must not outlive the executor.
  std::shared_ptr<Strand> NewStrand();

  // Runs every task already posted, then joins the threads; later Posts are dropped (their task
  // is destroyed without running). Idempotent.
  void Stop();

  int threads() const { return static_cast<int>(threads_.size()); }
  // Tasks running now.
  int running() const;
  // Tasks posted but not started.
  int queued() const;

 private:
  friend class Strand;
  void Run();

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::shared_ptr<Strand>> ready_;  // strands with a task and none running
  bool stopping_ = false;
  int running_ = 0;
  int queued_ = 0;
  std::string name_;
  std::vector<std::thread> threads_;
};

// A sequence of tasks of one StrandExecutor that run one at a time, in order.
class StrandExecutor::Strand : public std::enable_shared_from_this<Strand> {
 public:
  explicit Strand(StrandExecutor* executor) : executor_(executor) {}
  // Queues `task` after the strand's earlier tasks. False (task dropped) once the executor stopped.
  bool Post(std::function<void()> task);

 private:
  friend class StrandExecutor;
  StrandExecutor* executor_;
  std::deque<std::function<void()>> tasks_;  // guarded by executor_->mu_
  bool scheduled_ = false;                   // in ready_ or running
};

}  // namespace scape::server
