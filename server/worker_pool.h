#pragma once

// A fixed pool of threads running tasks posted to strands: the tasks of one strand run one at a
// time in the order they were posted (a session's frames, which tracking needs in order), different
// strands run in parallel, and a strand with more work goes to the back of the queue after each
// task, so busy strands share the threads round robin. Fits run here, never on gRPC's threads.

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

class WorkerPool {
 public:
  class Strand;

  // Starts `threads` (>= 1) threads named `name` in logs.
  WorkerPool(int threads, std::string name);
  // Stop() and join.
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  std::shared_ptr<Strand> NewStrand();

  // Runs every task already posted, then joins the threads; later Posts are dropped (their task
  // is destroyed without running). Idempotent.
  void Stop();

  int threads() const { return static_cast<int>(threads_.size()); }
  // Tasks running now and tasks posted but not started.
  int running() const;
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

class WorkerPool::Strand : public std::enable_shared_from_this<Strand> {
 public:
  explicit Strand(WorkerPool* pool) : pool_(pool) {}
  // Queues `task` after the strand's earlier tasks. False (task dropped) once the pool stopped.
  bool Post(std::function<void()> task);

 private:
  friend class WorkerPool;
  WorkerPool* pool_;
  std::deque<std::function<void()>> tasks_;  // guarded by pool_->mu_
  bool scheduled_ = false;                   // in ready_ or running
};

}  // namespace scape::server
