#include "server/strand_executor.h"

#include <utility>

namespace scape::server {

StrandExecutor::StrandExecutor(int threads, std::string name) : name_(std::move(name)) {
  if (threads < 1) threads = 1;
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
}

StrandExecutor::~StrandExecutor() { Stop(); }

std::shared_ptr<StrandExecutor::Strand> StrandExecutor::NewStrand() {
  return std::make_shared<Strand>(this);
}

bool StrandExecutor::Strand::Post(std::function<void()> task) {
  std::lock_guard<std::mutex> lock(executor_->mu_);
  if (executor_->stopping_) return false;
  tasks_.push_back(std::move(task));
  ++executor_->queued_;
  if (!scheduled_) {
    scheduled_ = true;
    executor_->ready_.push_back(shared_from_this());
    executor_->cv_.notify_one();
  }
  return true;
}

void StrandExecutor::Run() {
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

void StrandExecutor::Stop() {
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

int StrandExecutor::running() const {
  std::lock_guard<std::mutex> lock(mu_);
  return running_;
}

int StrandExecutor::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return queued_;
}

}  // namespace scape::server
