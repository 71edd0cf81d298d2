#pragma once

// Batch fitting jobs (SubmitJob … ListJobs): a job is a private session fitted frame by frame on
// the fitting executor once it holds a fit slot; it waits in a bounded queue until then. Jobs and
// their results are kept in memory; the oldest finished ones are forgotten beyond
// max_retained_jobs.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "scape/v1/fitting_service.pb.h"
#include "server/fit_slots.h"
#include "server/request_validation.h"
#include "server/session.h"
#include "server/strand_executor.h"

namespace scape::server {

// A WatchJob call. Both methods are called with the job's mutex held; what they return is done by
// the caller after it lets go of the mutex.
class JobWatcher {
 public:
  enum class Action { kNone, kWrite, kFinish };
  virtual ~JobWatcher() = default;
  // The job changed: prepare the next message if nothing is being written.
  virtual Action OnJobChanged() = 0;
  // Carries out an action OnJobChanged returned (the job's mutex not held).
  virtual void Act(Action action) = 0;
};

// One batch job: what was submitted, the strand's working state, and under `mu` its state,
// results and progress as GetJob and WatchJob report them.
struct Job {
  // Set at submission, then read-only.
  std::string id, label;
  CameraRig rig;
  SequenceFitOptions options;
  ResultFields fields;
  std::optional<BodyParams> start;
  int frames_total = 0;

  std::atomic<bool> cancel{false};
  std::vector<DecodedFrame> frames;  // the strand's; each is released once fitted
  std::shared_ptr<Session> session;  // the strand's

  std::mutex mu;  // guards the rest, and the watchers' state
  v1::JobState state = v1::JOB_STATE_QUEUED;
  std::vector<v1::FrameResult> results;
  v1::JobProgress progress;
  int error_code = 0;
  std::string error_message;
  double created_unix_s = 0, started_unix_s = 0, finished_unix_s = 0;
  std::set<JobWatcher*> watchers;

  // The job as a message (mu held).
  void SnapshotLocked(v1::Job* out, bool include_results) const;
  bool TerminalLocked() const {
    return state == v1::JOB_STATE_SUCCEEDED || state == v1::JOB_STATE_FAILED ||
           state == v1::JOB_STATE_CANCELLED;
  }
  // Tells every watcher about a change; unlocks `lock` (on mu) before acting.
  void NotifyAndUnlock(std::unique_lock<std::mutex>& lock);
};

// The jobs of one daemon: the queue waiting for fit slots, the jobs running on the fitting
// executor (one strand each) and the jobs kept after they ended. Thread-safe.
class JobManager {
 public:
  // `engine`, `fit_executor` and `slots` outlive the manager; `max_queued` (>= 0) jobs may wait
  // while every slot is held, `max_retained` (>= 1) finished jobs are kept.
  JobManager(const ModelEngine* engine, StrandExecutor* fit_executor, FitSlots* slots,
             int max_queued, int max_retained);

  // Queues the job (ResourceExhausted when max_queued jobs wait) and starts it when a slot is free.
  absl::StatusOr<std::shared_ptr<Job>> Submit(std::shared_ptr<Job> job);
  // NotFound naming the id.
  absl::StatusOr<std::shared_ptr<Job>> Find(const std::string& id) const;
  // Cancels a queued or running job (a running one stops within one annealing layer);
  // FailedPrecondition for a job that already ended.
  absl::StatusOr<v1::Job> Cancel(const std::string& id);
  // Newest first, optionally of one state, at most `limit` (0: all); without results.
  std::vector<v1::Job> List(v1::JobState state, int limit) const;

  // Starts queued jobs while slots are free (the slots' release callback).
  void StartQueued();
  // Shutdown: stops starting jobs and cancels the queued ones; CancelRunning cancels the rest.
  void StopAccepting(const std::string& why);
  void CancelRunning();
  // Waits until no job runs, at most until `deadline`; true when none runs (the last job gives
  // its fit slot back just after it stops counting as running).
  bool WaitIdle(SteadyClock::time_point deadline);

  // Jobs waiting for a slot, and jobs running.
  int queued() const;
  int running() const;

 private:
  void Run(const std::shared_ptr<Job>& job);
  void FitFrameTask(const std::shared_ptr<Job>& job, int i);
  void FinishTask(const std::shared_ptr<Job>& job);
  void EvictLocked();

  const ModelEngine* engine_;
  StrandExecutor* fit_executor_;
  FitSlots* slots_;
  const int max_queued_, max_retained_;

  mutable std::mutex mu_;
  std::condition_variable idle_cv_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  std::deque<std::string> order_;  // submission order, for eviction and listing
  std::deque<std::shared_ptr<Job>> queue_;
  int running_ = 0;
  bool accepting_ = true;
};

// Unix time now, seconds.
double UnixNow();

}  // namespace scape::server
