// The job manager against real jobs on a real fitting executor with a tube model: a job's life
// (queued, running, succeeded with its results in order), the queue's order and bound, cancelling
// queued and running jobs, failures, listing, forgetting old jobs, and shutdown.

#include "server/job_manager.h"

#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/raster/cpu_rasterizer.h"
#include "proto/service_convert.h"
#include "server/daemon.h"
#include "server/fit_slots.h"
#include "server/metrics.h"
#include "server/model_engine.h"
#include "server/strand_executor.h"
#include "tests/server/daemon_fixture.h"

namespace scape::server {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// Search options that fit a frame of the tube in a fraction of a second (the plumbing is under
// test, not the recovery).
v1::FitOptions UnitOptions() {
  v1::FitOptions o = testing::FastOptions();
  o.mutable_cold()->set_particles(16);
  o.mutable_cold()->set_layers(2);
  o.mutable_track()->set_particles(8);
  o.mutable_track()->set_layers(2);
  o.set_kinematic_jumps(false);
  o.set_hierarchical(false);
  o.set_cold_restarts(1);
  o.set_shape_rounds(0);
  o.set_supersample(1);
  return o;
}

// Records every change a job goes through, as "<label>:<state>" when its state changed.
class StateLog {
 public:
  class Watcher : public JobWatcher {
   public:
    Watcher(StateLog* log, Job* job) : log_(log), job_(job) {}
    Action OnJobChanged() override {
      if (job_->state != last_) {
        last_ = job_->state;
        log_->Add(job_->label + ":" + v1::JobState_Name(job_->state));
      }
      return Action::kNone;
    }
    void Act(Action) override {}

   private:
    StateLog* log_;
    Job* job_;
    v1::JobState last_ = v1::JOB_STATE_QUEUED;
  };

  // Watches `job` from now on (before it is submitted).
  void Watch(const std::shared_ptr<Job>& job) {
    watchers_.push_back(std::make_unique<Watcher>(this, job.get()));
    std::lock_guard<std::mutex> lock(job->mu);
    job->watchers.insert(watchers_.back().get());
  }
  void Add(std::string s) {
    std::lock_guard<std::mutex> lock(mu_);
    entries_.push_back(std::move(s));
  }
  std::vector<std::string> entries() {
    std::lock_guard<std::mutex> lock(mu_);
    return entries_;
  }

 private:
  std::mutex mu_;
  std::vector<std::string> entries_;
  std::vector<std::unique_ptr<Watcher>> watchers_;
};

class JobManagerTest : public ::testing::Test {
 protected:
  static constexpr double kWaitSeconds = 60;  // only keeps a broken manager from hanging the test

  void SetUp() override {
    engine_.model = testing::TubeModelForServer();
    engine_.model_path = "(in process)";
    engine_.renderer = std::shared_ptr<SilhouetteRenderer>(CpuRasterizer::Create().value());
    engine_.renderer_name = "cpu";
    engine_.synthesizer = Synthesizer::Create(engine_.model).value();
    engine_.defaults = DefaultFitOptions(1);
    engine_.metrics = &metrics_;
  }

  // A manager with `slots` fit slots, `max_queued` waiting jobs and `max_retained` kept.
  void Make(int slots, int max_queued, int max_retained) {
    slots_ = std::make_unique<FitSlots>(slots);
    manager_ =
        std::make_unique<JobManager>(&engine_, &executor_, slots_.get(), max_queued, max_retained);
    JobManager* manager = manager_.get();
    slots_->set_on_release([manager] { manager->StartQueued(); });
  }

  // A job of `frames` frames of the fixture's motion; `slow` keeps each frame busy until cancelled.
  std::shared_ptr<Job> NewJob(const std::string& label, int frames, bool slow = false) {
    auto job = std::make_shared<Job>();
    job->id = NewId("j-");
    job->label = label;
    job->rig = rig_;
    const v1::FitOptions proto = slow ? testing::SlowOptions() : UnitOptions();
    job->options =
        FitOptionsFromProto(proto, engine_.defaults, 1, engine_.model->NumBetas(), "options")
            .value();
    job->fields = ResultFields::From(proto);
    for (int i = 0; i < frames; ++i) {
      DecodedFrame f;
      f.index = 2 * i;  // increasing, not consecutive
      f.timestamp_s = i / 30.0;
      f.masks = testing::RenderMasks(*engine_.model, rig_, testing::TruthBody(*engine_.model, i));
      f.views = rig_.NumCameras();
      job->frames.push_back(std::move(f));
    }
    job->frames_total = frames;
    return job;
  }

  v1::Job Snapshot(const std::shared_ptr<Job>& job, bool results = false) {
    std::lock_guard<std::mutex> lock(job->mu);
    v1::Job out;
    job->SnapshotLocked(&out, results);
    return out;
  }

  bool WaitIdle() {
    return manager_->WaitIdle(SteadyClock::now() +
                              std::chrono::duration_cast<SteadyClock::duration>(
                                  std::chrono::duration<double>(kWaitSeconds)));
  }

  // Declared so that the executor stops (running what was posted) before the manager, the slots
  // and the engine its tasks use go.
  // True once every slot is given back (a job gives its slot back just after it stops running).
  bool SlotsFree() {
    return testing::Eventually([&] { return slots_->in_use() == 0; }, kWaitSeconds);
  }

  // True once no job waits or runs and every slot is given back.
  bool Settled() {
    return testing::Eventually([&] { return manager_->queued() == 0; }, kWaitSeconds) &&
           WaitIdle() && SlotsFree();
  }

  Metrics metrics_;
  ModelEngine engine_;
  CameraRig rig_ = testing::SmallRing();
  std::unique_ptr<FitSlots> slots_;
  std::unique_ptr<JobManager> manager_;
  StrandExecutor executor_{2, "fit"};
};

TEST_F(JobManagerTest, AJobRunsToSuccessWithOneResultPerFrameInOrder) {
  Make(1, 4, 16);
  auto job = NewJob("two", 2);
  StateLog log;
  log.Watch(job);
  const double before = UnixNow();
  ASSERT_TRUE(manager_->Submit(job).ok());
  ASSERT_TRUE(WaitIdle());
  const v1::Job done = Snapshot(job, true);
  EXPECT_EQ(done.state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(done.label(), "two");
  EXPECT_EQ(done.frames_total(), 2);
  EXPECT_EQ(done.frames_done(), 2);
  ASSERT_EQ(done.results_size(), 2);
  EXPECT_EQ(done.results(0).index(), 0);
  EXPECT_EQ(done.results(1).index(), 2);
  EXPECT_FALSE(done.results(0).has_error());
  EXPECT_EQ(done.error_code(), 0);
  EXPECT_GT(done.progress().layers(), 0);  // the fits reported their progress
  EXPECT_GE(done.created_unix_s(), before);
  EXPECT_GE(done.started_unix_s(), done.created_unix_s());
  EXPECT_GE(done.finished_unix_s(), done.started_unix_s());
  EXPECT_THAT(log.entries(), ElementsAre("two:JOB_STATE_RUNNING", "two:JOB_STATE_SUCCEEDED"));
  EXPECT_TRUE(SlotsFree());
  EXPECT_EQ(manager_->running(), 0);
  EXPECT_EQ(manager_->queued(), 0);
  EXPECT_EQ(manager_->Find(job->id).value(), job);
}

TEST_F(JobManagerTest, JobsWaitForASlotAndStartInSubmissionOrder) {
  Make(1, 4, 16);
  ASSERT_TRUE(slots_->TryAcquire());  // the one slot is busy (a stream, say)
  StateLog log;
  std::vector<std::shared_ptr<Job>> jobs = {NewJob("a", 1), NewJob("b", 1), NewJob("c", 1)};
  for (const auto& job : jobs) {
    log.Watch(job);
    ASSERT_TRUE(manager_->Submit(job).ok());
  }
  EXPECT_EQ(manager_->queued(), 3);
  EXPECT_EQ(manager_->running(), 0);
  for (const auto& job : jobs) EXPECT_EQ(Snapshot(job).state(), v1::JOB_STATE_QUEUED);

  slots_->Release();  // the release starts the first queued job, its end the next one
  ASSERT_TRUE(testing::Eventually([&] { return manager_->queued() == 0; }, kWaitSeconds));
  ASSERT_TRUE(WaitIdle());
  EXPECT_THAT(log.entries(),
              ElementsAre("a:JOB_STATE_RUNNING", "a:JOB_STATE_SUCCEEDED", "b:JOB_STATE_RUNNING",
                          "b:JOB_STATE_SUCCEEDED", "c:JOB_STATE_RUNNING", "c:JOB_STATE_SUCCEEDED"));
  EXPECT_TRUE(SlotsFree());
}

TEST_F(JobManagerTest, TheQueueIsBoundedWhileEverySlotIsBusy) {
  Make(1, 2, 16);
  ASSERT_TRUE(slots_->TryAcquire());
  ASSERT_TRUE(manager_->Submit(NewJob("a", 0)).ok());
  ASSERT_TRUE(manager_->Submit(NewJob("b", 0)).ok());
  auto third = manager_->Submit(NewJob("c", 0));
  ASSERT_FALSE(third.ok());
  EXPECT_EQ(third.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(third.status().message(), HasSubstr("max_queued_jobs (2)"));
  EXPECT_EQ(manager_->queued(), 2);
  EXPECT_EQ(manager_->List(v1::JOB_STATE_UNSPECIFIED, 0).size(),
            2u);  // the refused one is not kept
  slots_->Release();
  ASSERT_TRUE(testing::Eventually([&] { return manager_->queued() == 0; }, kWaitSeconds));
  ASSERT_TRUE(WaitIdle());
}

TEST_F(JobManagerTest, CancellingAQueuedJobEndsItWithoutRunningIt) {
  Make(1, 4, 16);
  ASSERT_TRUE(slots_->TryAcquire());
  auto job = NewJob("q", 1);
  StateLog log;
  log.Watch(job);
  ASSERT_TRUE(manager_->Submit(job).ok());
  auto cancelled = manager_->Cancel(job->id);
  ASSERT_TRUE(cancelled.ok()) << cancelled.status();
  EXPECT_EQ(cancelled->state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(cancelled->error_code(), static_cast<int>(absl::StatusCode::kCancelled));
  EXPECT_EQ(cancelled->error_message(), "cancelled by CancelJob");
  EXPECT_EQ(manager_->queued(), 0);

  slots_->Release();  // a free slot does not start it
  EXPECT_EQ(manager_->running(), 0);
  EXPECT_EQ(slots_->in_use(), 0);
  EXPECT_EQ(Snapshot(job).frames_done(), 0);
  EXPECT_THAT(log.entries(), ElementsAre("q:JOB_STATE_CANCELLED"));

  auto again = manager_->Cancel(job->id);
  EXPECT_EQ(again.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(again.status().message(), HasSubstr("already ended (CANCELLED)"));
}

TEST_F(JobManagerTest, CancellingARunningJobStopsItsFit) {
  Make(1, 4, 16);
  auto job = NewJob("slow", 3, /*slow=*/true);
  ASSERT_TRUE(manager_->Submit(job).ok());
  ASSERT_TRUE(testing::Eventually([&] { return Snapshot(job).progress().layer() > 0; },
                                  kWaitSeconds));  // fitting frame 0
  auto cancelled = manager_->Cancel(job->id);
  ASSERT_TRUE(cancelled.ok()) << cancelled.status();
  EXPECT_EQ(cancelled->state(), v1::JOB_STATE_RUNNING);  // it stops within one annealing layer
  ASSERT_TRUE(WaitIdle());
  const v1::Job done = Snapshot(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(done.error_code(), static_cast<int>(absl::StatusCode::kCancelled));
  EXPECT_EQ(done.error_message(), "cancelled by CancelJob");
  EXPECT_LT(done.frames_done(), 3);
  EXPECT_TRUE(SlotsFree());
}

TEST_F(JobManagerTest, AJobWhoseSessionCannotBeMadeFails) {
  Make(1, 4, 16);
  auto job = NewJob("bad", 2);
  BodyParams start;
  start.betas = Eigen::VectorXd::Zero(engine_.model->NumBetas() + 4);  // not the model's shape
  start.body_pose = Eigen::VectorXd::Zero(engine_.model->skeleton.NumPoseDofs());
  job->start = start;
  ASSERT_TRUE(manager_->Submit(job).ok());
  ASSERT_TRUE(WaitIdle());
  const v1::Job done = Snapshot(job, true);
  EXPECT_EQ(done.state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(done.error_code(), 0);
  EXPECT_FALSE(done.error_message().empty());
  EXPECT_EQ(done.results_size(), 0);
  EXPECT_TRUE(SlotsFree());
}

TEST_F(JobManagerTest, UnknownIdsAreNotFound) {
  Make(1, 4, 16);
  auto found = manager_->Find("j-nope");
  EXPECT_EQ(found.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(found.status().message(), HasSubstr("j-nope"));
  EXPECT_EQ(manager_->Cancel("j-nope").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(JobManagerTest, ListsNewestFirstByStateAndUpToALimit) {
  Make(1, 4, 16);
  auto done = NewJob("done", 0);
  ASSERT_TRUE(manager_->Submit(done).ok());
  ASSERT_TRUE(Settled());
  ASSERT_TRUE(slots_->TryAcquire());
  ASSERT_TRUE(manager_->Submit(NewJob("first", 0)).ok());
  ASSERT_TRUE(manager_->Submit(NewJob("second", 0)).ok());

  std::vector<std::string> labels;
  for (const v1::Job& j : manager_->List(v1::JOB_STATE_UNSPECIFIED, 0)) {
    labels.push_back(j.label());
    EXPECT_EQ(j.results_size(), 0);
  }
  EXPECT_THAT(labels, ElementsAre("second", "first", "done"));
  const auto limited = manager_->List(v1::JOB_STATE_UNSPECIFIED, 1);
  ASSERT_EQ(limited.size(), 1u);
  EXPECT_EQ(limited[0].label(), "second");
  const auto succeeded = manager_->List(v1::JOB_STATE_SUCCEEDED, 0);
  ASSERT_EQ(succeeded.size(), 1u);
  EXPECT_EQ(succeeded[0].label(), "done");
  EXPECT_EQ(manager_->List(v1::JOB_STATE_QUEUED, 0).size(), 2u);
  slots_->Release();
  ASSERT_TRUE(testing::Eventually([&] { return manager_->queued() == 0; }, kWaitSeconds));
  ASSERT_TRUE(WaitIdle());
}

TEST_F(JobManagerTest, ForgetsTheOldestFinishedJobsBeyondMaxRetained) {
  Make(1, 4, 2);
  std::vector<std::shared_ptr<Job>> jobs;
  for (int i = 0; i < 4; ++i) {
    jobs.push_back(NewJob("j" + std::to_string(i), 0));
    ASSERT_TRUE(manager_->Submit(jobs.back()).ok());
    ASSERT_TRUE(Settled());
    EXPECT_EQ(Snapshot(jobs.back()).state(), v1::JOB_STATE_SUCCEEDED);
  }
  // At the fourth submission three jobs had finished: the oldest went.
  EXPECT_EQ(manager_->Find(jobs[0]->id).status().code(), absl::StatusCode::kNotFound);
  for (int i = 1; i < 4; ++i) EXPECT_TRUE(manager_->Find(jobs[i]->id).ok()) << i;
}

TEST_F(JobManagerTest, StopAcceptingCancelsTheQueueAndRefusesNewJobs) {
  Make(1, 4, 16);
  ASSERT_TRUE(slots_->TryAcquire());
  auto queued = NewJob("queued", 1);
  ASSERT_TRUE(manager_->Submit(queued).ok());
  manager_->StopAccepting("cancelled: shutting down");
  const v1::Job q = Snapshot(queued);
  EXPECT_EQ(q.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(q.error_code(), static_cast<int>(absl::StatusCode::kUnavailable));
  EXPECT_EQ(q.error_message(), "cancelled: shutting down");
  EXPECT_GT(q.finished_unix_s(), 0);
  EXPECT_EQ(manager_->queued(), 0);

  auto refused = manager_->Submit(NewJob("late", 1));
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kUnavailable);
  slots_->Release();  // StartQueued starts nothing any more
  EXPECT_EQ(manager_->running(), 0);
  EXPECT_TRUE(SlotsFree());
}

TEST_F(JobManagerTest, CancelRunningStopsTheRunningJobsAndWaitIdleSeesThemEnd) {
  Make(2, 4, 16);
  auto job = NewJob("slow", 2, /*slow=*/true);
  ASSERT_TRUE(manager_->Submit(job).ok());
  ASSERT_TRUE(
      testing::Eventually([&] { return Snapshot(job).progress().layer() > 0; }, kWaitSeconds));
  EXPECT_EQ(manager_->running(), 1);
  EXPECT_FALSE(manager_->WaitIdle(SteadyClock::now() + std::chrono::milliseconds(20)));
  manager_->StopAccepting("cancelled: shutting down");
  manager_->CancelRunning();
  ASSERT_TRUE(WaitIdle());
  const v1::Job done = Snapshot(job);
  EXPECT_EQ(done.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(done.error_message(), "cancelled: scaped shut down before the job ended");
  EXPECT_EQ(manager_->running(), 0);
}

}  // namespace
}  // namespace scape::server
