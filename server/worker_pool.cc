#include "server/worker_pool.h"

#include <utility>

namespace scape::server {

WorkerPool::WorkerPool(int threads, std::string name) : name_(std::move(name)) {
  if (threads < 1) threads = 1;
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
}

WorkerPool::~WorkerPool() { Stop(); }

std::shared_ptr<WorkerPool::Strand> WorkerPool::NewStrand() {
  return std::make_shared<Strand>(this);
}

bool WorkerPool::Strand::Post(std::function<void()> task) {
  std::lock_guard<std::mutex> lock(pool_->mu_);
  if (pool_->stopping_) return false;
  tasks_.push_back(std::move(task));
  ++pool_->queued_;
  if (!scheduled_) {
    scheduled_ = true;
    pool_->ready_.push_back(shared_from_this());
    pool_->cv_.notify_one();
  }
  return true;
}

void WorkerPool::Run() {
  std::unique_lock<std::mutex> lock(mu_);
  for (;;) {
    cv_.wait(lock, [&] { return stopping_ || !ready_.empty(); });
    if (ready_.empty()) {
      if (stopping_) return;
      continue;
    }
    std::shared_ptr<Strand> strand = std::move(ready_.front());
    ready_.pop_front();
    std::function<void()> task = std::move(strand->tasks_.front());
    strand->tasks_.pop_front();
    --queued_;
    ++running_;
    lock.unlock();
    task();
    task = nullptr;  // destroy captures outside the lock
    lock.lock();
    --running_;
    if (!strand->tasks_.empty()) {
      ready_.push_back(std::move(strand));
      cv_.notify_one();
    } else {
      strand->scheduled_ = false;
    }
  }
}

void WorkerPool::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  for (std::thread& t : threads_)
    if (t.joinable()) t.join();
  threads_.clear();
}

int WorkerPool::running() const {
  std::lock_guard<std::mutex> lock(mu_);
  return running_;
}

int WorkerPool::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return queued_;
}

}  // namespace scape::server
