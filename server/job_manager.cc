#include "server/job_manager.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/str_cat.h"

namespace scape::server {

double UnixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

namespace {

const char* StateName(v1::JobState s) {
  switch (s) {
    case v1::JOB_STATE_QUEUED:
      return "QUEUED";
    case v1::JOB_STATE_RUNNING:
      return "RUNNING";
    case v1::JOB_STATE_SUCCEEDED:
      return "SUCCEEDED";
    case v1::JOB_STATE_FAILED:
      return "FAILED";
    case v1::JOB_STATE_CANCELLED:
      return "CANCELLED";
    default:
      return "UNSPECIFIED";
  }
}

}  // namespace

void Job::SnapshotLocked(v1::Job* out, bool include_results) const {
  out->set_job_id(id);
  out->set_label(label);
  out->set_state(state);
  out->set_frames_total(frames_total);
  out->set_frames_done(static_cast<int>(results.size()));
  *out->mutable_progress() = progress;
  out->set_error_code(error_code);
  out->set_error_message(error_message);
  out->set_created_unix_s(created_unix_s);
  out->set_started_unix_s(started_unix_s);
  out->set_finished_unix_s(finished_unix_s);
  if (include_results)
    for (const v1::FrameResult& r : results) *out->add_results() = r;
}

void Job::NotifyAndUnlock(std::unique_lock<std::mutex>& lock) {
  std::vector<std::pair<JobWatcher*, JobWatcher::Action>> actions;
  for (JobWatcher* w : watchers) {
    const JobWatcher::Action a = w->OnJobChanged();
    if (a != JobWatcher::Action::kNone) actions.emplace_back(w, a);
  }
  lock.unlock();
  for (auto& [w, a] : actions) w->Act(a);
}

JobManager::JobManager(const ModelEngine* engine, StrandExecutor* fit_executor, FitSlots* slots,
                       int max_queued, int max_retained)
    : engine_(engine),
      fit_executor_(fit_executor),
      slots_(slots),
      max_queued_(max_queued),
      max_retained_(max_retained) {}

absl::StatusOr<std::shared_ptr<Job>> JobManager::Submit(std::shared_ptr<Job> job) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!accepting_) return absl::UnavailableError("scaped is shutting down");
    if (static_cast<int>(queue_.size()) >= max_queued_ && slots_->in_use() >= slots_->max())
      return absl::ResourceExhaustedError(
          absl::StrCat("max_queued_jobs (", max_queued_, ") jobs are waiting; submit later"));
    job->created_unix_s = UnixNow();
    jobs_[job->id] = job;
    order_.push_back(job->id);
    queue_.push_back(job);
    EvictLocked();
  }
  StartQueued();
  return job;
}

void JobManager::EvictLocked() {
  int finished = 0;
  for (const std::string& id : order_) {
    const auto it = jobs_.find(id);
    std::lock_guard<std::mutex> l(it->second->mu);
    finished += it->second->TerminalLocked();
  }
  for (auto it = order_.begin(); finished > max_retained_ && it != order_.end();) {
    const auto j = jobs_.find(*it);
    bool terminal;
    {
      std::lock_guard<std::mutex> l(j->second->mu);
      terminal = j->second->TerminalLocked();
    }
    if (terminal) {
      jobs_.erase(j);
      it = order_.erase(it);
      --finished;
    } else {
      ++it;
    }
  }
}

absl::StatusOr<std::shared_ptr<Job>> JobManager::Find(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = jobs_.find(id);
  if (it == jobs_.end())
    return absl::NotFoundError(
        absl::StrCat("job_id: no job \"", id, "\" (never submitted, or forgotten)"));
  return it->second;
}

void JobManager::StartQueued() {
  for (;;) {
    std::shared_ptr<Job> job;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!accepting_ || queue_.empty()) return;
      if (!slots_->TryAcquire()) return;
      job = std::move(queue_.front());
      queue_.pop_front();
      ++running_;
    }
    Run(job);
  }
}

void JobManager::Run(const std::shared_ptr<Job>& job) {
  {
    std::unique_lock<std::mutex> lock(job->mu);
    job->state = v1::JOB_STATE_RUNNING;
    job->started_unix_s = UnixNow();
    job->NotifyAndUnlock(lock);
  }
  Log()->info("job={} label=\"{}\" state=RUNNING frames={}", job->id, job->label,
              job->frames_total);
  std::shared_ptr<StrandExecutor::Strand> strand = fit_executor_->NewStrand();
  for (int i = 0; i < job->frames_total; ++i)
    strand->Post([this, job, i] { FitFrameTask(job, i); });
  if (!strand->Post([this, job] { FinishTask(job); })) FinishTask(job);
}

void JobManager::FitFrameTask(const std::shared_ptr<Job>& job, int i) {
  DecodedFrame frame = std::move(job->frames[i]);
  if (job->cancel.load()) return;
  if (!job->session) {
    {
      std::lock_guard<std::mutex> lock(job->mu);
      if (job->error_code != 0) return;
    }
    auto session = Session::Create(engine_, job->id, job->label, job->rig, job->options,
                                   job->fields, job->start ? &*job->start : nullptr);
    if (!session.ok()) {
      std::lock_guard<std::mutex> lock(job->mu);
      job->error_code = static_cast<int>(session.status().code());
      job->error_message = std::string(session.status().message());
      return;
    }
    job->session = std::move(*session);
  }
  FitControl control;
  control.cancel = &job->cancel;
  control.frame = frame.index;
  control.progress = [job](const FitProgress& p) {
    std::unique_lock<std::mutex> lock(job->mu);
    v1::JobProgress& g = job->progress;
    g.set_frame_index(p.frame);
    g.set_stage(p.stage);
    g.set_layer(p.layer);
    g.set_layers(p.layers);
    g.set_best_cost(p.best_cost);
    g.set_evaluations(p.evaluations);
    job->NotifyAndUnlock(lock);
  };
  v1::FrameResult r = job->session->Fit(frame, control, 0, absl::StrCat("job ", job->id));
  std::unique_lock<std::mutex> lock(job->mu);
  job->results.push_back(std::move(r));
  job->NotifyAndUnlock(lock);
}

void JobManager::FinishTask(const std::shared_ptr<Job>& job) {
  job->session.reset();
  job->frames.clear();
  std::string state;
  {
    std::unique_lock<std::mutex> lock(job->mu);
    if (job->error_code != 0) {
      job->state = v1::JOB_STATE_FAILED;
    } else if (job->cancel.load() && static_cast<int>(job->results.size()) < job->frames_total) {
      job->state = v1::JOB_STATE_CANCELLED;
      job->error_code = static_cast<int>(absl::StatusCode::kCancelled);
      if (job->error_message.empty()) job->error_message = "cancelled";
    } else {
      job->state = v1::JOB_STATE_SUCCEEDED;
    }
    job->finished_unix_s = UnixNow();
    state = StateName(job->state);
    Log()->info("job={} state={} frames_done={}/{} seconds={:.3f}", job->id, state,
                job->results.size(), job->frames_total, job->finished_unix_s - job->started_unix_s);
    job->NotifyAndUnlock(lock);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    --running_;
  }
  idle_cv_.notify_all();
  slots_->Release();
}

absl::StatusOr<v1::Job> JobManager::Cancel(const std::string& id) {
  absl::StatusOr<std::shared_ptr<Job>> found = Find(id);
  if (!found.ok()) return found.status();
  std::shared_ptr<Job> job = *found;
  bool was_queued = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = std::find(queue_.begin(), queue_.end(), job);
    if (it != queue_.end()) {
      queue_.erase(it);
      was_queued = true;
    }
  }
  std::unique_lock<std::mutex> lock(job->mu);
  if (job->TerminalLocked())
    return absl::FailedPreconditionError(
        absl::StrCat("job_id: job ", id, " already ended (", StateName(job->state), ")"));
  job->cancel.store(true);
  job->error_message = "cancelled by CancelJob";
  if (was_queued) {
    job->state = v1::JOB_STATE_CANCELLED;
    job->error_code = static_cast<int>(absl::StatusCode::kCancelled);
    job->finished_unix_s = UnixNow();
  }
  v1::Job out;
  job->SnapshotLocked(&out, false);
  job->NotifyAndUnlock(lock);
  Log()->info("job={} cancel requested (was {})", id, was_queued ? "queued" : "running");
  return out;
}

std::vector<v1::Job> JobManager::List(v1::JobState state, int limit) const {
  std::vector<v1::Job> out;
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = order_.rbegin(); it != order_.rend(); ++it) {
    const auto j = jobs_.find(*it);
    if (j == jobs_.end()) continue;
    std::lock_guard<std::mutex> l(j->second->mu);
    if (state != v1::JOB_STATE_UNSPECIFIED && j->second->state != state) continue;
    j->second->SnapshotLocked(&out.emplace_back(), false);
    if (limit > 0 && static_cast<int>(out.size()) >= limit) break;
  }
  return out;
}

void JobManager::StopAccepting(const std::string& why) {
  std::deque<std::shared_ptr<Job>> queued;
  {
    std::lock_guard<std::mutex> lock(mu_);
    accepting_ = false;
    queued.swap(queue_);
  }
  for (const std::shared_ptr<Job>& job : queued) {
    std::unique_lock<std::mutex> lock(job->mu);
    job->cancel.store(true);
    job->state = v1::JOB_STATE_CANCELLED;
    job->error_code = static_cast<int>(absl::StatusCode::kUnavailable);
    job->error_message = why;
    job->finished_unix_s = UnixNow();
    job->NotifyAndUnlock(lock);
  }
}

void JobManager::CancelRunning() {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& [id, job] : jobs_) {
    std::lock_guard<std::mutex> l(job->mu);
    if (job->state == v1::JOB_STATE_RUNNING) {
      job->cancel.store(true);
      job->error_message = "cancelled: scaped shut down before the job ended";
    }
  }
}

bool JobManager::WaitIdle(SteadyClock::time_point deadline) {
  std::unique_lock<std::mutex> lock(mu_);
  return idle_cv_.wait_until(lock, deadline, [&] { return running_ == 0; });
}

int JobManager::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(queue_.size());
}

int JobManager::running() const {
  std::lock_guard<std::mutex> lock(mu_);
  return running_;
}

}  // namespace scape::server
