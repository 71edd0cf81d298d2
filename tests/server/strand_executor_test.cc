// The strand executor: order and exclusion within a strand, parallelism across strands, round
// robin between busy strands, the counts it reports and what Stop promises.

#include "server/strand_executor.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"

namespace scape::server {
namespace {

using ::testing::ElementsAre;
using ::testing::ElementsAreArray;

// A gate tasks wait at until the test opens it.
class Gate {
 public:
  void Open() {
    std::lock_guard<std::mutex> lock(mu_);
    open_ = true;
    cv_.notify_all();
  }
  // False when the gate stayed shut for `seconds` (a broken executor must not hang the test).
  bool Wait(double seconds = 30) {
    std::unique_lock<std::mutex> lock(mu_);
    return cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return open_; });
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  bool open_ = false;
};

// A list many threads append to.
class Record {
 public:
  void Add(std::string s) {
    std::lock_guard<std::mutex> lock(mu_);
    items_.push_back(std::move(s));
  }
  std::vector<std::string> items() {
    std::lock_guard<std::mutex> lock(mu_);
    return items_;
  }

 private:
  std::mutex mu_;
  std::vector<std::string> items_;
};

TEST(StrandExecutor, RunsTheTasksOfAStrandInOrderAndNeverTwoAtOnce) {
  StrandExecutor executor(4, "test");
  auto strand = executor.NewStrand();
  constexpr int kTasks = 200;
  std::vector<int> order;  // written by the strand's tasks only, one at a time
  std::atomic<int> inside{0}, overlaps{0};
  std::promise<void> done;
  for (int i = 0; i < kTasks; ++i)
    ASSERT_TRUE(strand->Post([&, i] {
      if (inside.fetch_add(1) != 0) overlaps.fetch_add(1);
      std::this_thread::yield();
      order.push_back(i);
      inside.fetch_sub(1);
      if (i == kTasks - 1) done.set_value();
    }));
  ASSERT_EQ(done.get_future().wait_for(std::chrono::seconds(30)), std::future_status::ready);
  EXPECT_EQ(overlaps.load(), 0);
  std::vector<int> want(kTasks);
  for (int i = 0; i < kTasks; ++i) want[i] = i;
  EXPECT_THAT(order, ElementsAreArray(want));
}

TEST(StrandExecutor, RunsDifferentStrandsInParallel) {
  // Each task waits for the other to have started: only two threads at once let both finish.
  StrandExecutor executor(2, "test");
  std::promise<void> a_started, b_started;
  std::shared_future<void> a = a_started.get_future().share();
  std::shared_future<void> b = b_started.get_future().share();
  std::atomic<bool> a_saw_b{false}, b_saw_a{false};
  std::promise<void> a_done, b_done;
  ASSERT_TRUE(executor.NewStrand()->Post([&] {
    a_started.set_value();
    a_saw_b = b.wait_for(std::chrono::seconds(30)) == std::future_status::ready;
    a_done.set_value();
  }));
  ASSERT_TRUE(executor.NewStrand()->Post([&] {
    b_started.set_value();
    b_saw_a = a.wait_for(std::chrono::seconds(30)) == std::future_status::ready;
    b_done.set_value();
  }));
  a_done.get_future().wait();
  b_done.get_future().wait();
  EXPECT_TRUE(a_saw_b.load());
  EXPECT_TRUE(b_saw_a.load());
}

TEST(StrandExecutor, BusyStrandsShareOneThreadRoundRobin) {
  StrandExecutor executor(1, "test");
  Gate gate;
  Record record;
  // The one thread waits at the gate while both strands queue three tasks each.
  ASSERT_TRUE(executor.NewStrand()->Post([&] { gate.Wait(); }));
  auto a = executor.NewStrand();
  auto b = executor.NewStrand();
  for (int i = 1; i <= 3; ++i) {
    ASSERT_TRUE(a->Post([&, i] { record.Add(absl::StrCat("a", i)); }));
    ASSERT_TRUE(b->Post([&, i] { record.Add(absl::StrCat("b", i)); }));
  }
  gate.Open();
  executor.Stop();
  EXPECT_THAT(record.items(), ElementsAre("a1", "b1", "a2", "b2", "a3", "b3"));
}

TEST(StrandExecutor, CountsTheTasksRunningAndQueued) {
  StrandExecutor executor(1, "test");
  Gate gate;
  std::promise<void> started;
  ASSERT_TRUE(executor.NewStrand()->Post([&] {
    started.set_value();
    gate.Wait();
  }));
  started.get_future().wait();
  auto other = executor.NewStrand();
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(other->Post([] {}));
  EXPECT_EQ(executor.threads(), 1);
  EXPECT_EQ(executor.running(), 1);
  EXPECT_EQ(executor.queued(), 3);
  gate.Open();
  executor.Stop();
  EXPECT_EQ(executor.running(), 0);
  EXPECT_EQ(executor.queued(), 0);
}

TEST(StrandExecutor, FewerThanOneThreadCountsAsOne) {
  StrandExecutor executor(0, "test");
  EXPECT_EQ(executor.threads(), 1);
  std::promise<void> ran;
  ASSERT_TRUE(executor.NewStrand()->Post([&] { ran.set_value(); }));
  EXPECT_EQ(ran.get_future().wait_for(std::chrono::seconds(30)), std::future_status::ready);
}

TEST(StrandExecutor, StopRunsTheTasksAlreadyPostedThenDropsLaterOnes) {
  StrandExecutor executor(1, "test");
  Gate gate;
  std::atomic<int> ran{0};
  auto strand = executor.NewStrand();
  ASSERT_TRUE(strand->Post([&] { gate.Wait(); }));
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(strand->Post([&] { ran.fetch_add(1); }));
  // Stop waits for the queued tasks, which wait for the gate.
  std::thread opener([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    gate.Open();
  });
  executor.Stop();
  opener.join();
  EXPECT_EQ(ran.load(), 5);

  // After Stop: Post says no, and the task is destroyed without running.
  auto token = std::make_shared<int>(0);
  std::weak_ptr<int> watch = token;
  EXPECT_FALSE(strand->Post([&ran, token] { ran.fetch_add(1); }));
  token.reset();
  EXPECT_TRUE(watch.expired());
  EXPECT_FALSE(executor.NewStrand()->Post([&] { ran.fetch_add(1); }));
  EXPECT_EQ(ran.load(), 5);
  executor.Stop();  // idempotent
  EXPECT_EQ(executor.threads(), 0);
}

TEST(StrandExecutor, TheDestructorRunsWhatWasPosted) {
  std::atomic<int> ran{0};
  {
    StrandExecutor executor(2, "test");
    for (int s = 0; s < 4; ++s) {
      auto strand = executor.NewStrand();
      for (int i = 0; i < 10; ++i) ASSERT_TRUE(strand->Post([&] { ran.fetch_add(1); }));
    }
  }
  EXPECT_EQ(ran.load(), 40);
}

TEST(StrandExecutor, ATaskMayPostTheNextTaskOfItsStrand) {
  StrandExecutor executor(2, "test");
  auto strand = executor.NewStrand();
  std::vector<int> order;
  std::promise<void> done;
  std::function<void(int)> step = [&](int i) {
    order.push_back(i);
    if (i == 9) return done.set_value();
    ASSERT_TRUE(strand->Post([&step, i] { step(i + 1); }));
  };
  ASSERT_TRUE(strand->Post([&] { step(0); }));
  ASSERT_EQ(done.get_future().wait_for(std::chrono::seconds(30)), std::future_status::ready);
  EXPECT_THAT(order, ElementsAre(0, 1, 2, 3, 4, 5, 6, 7, 8, 9));
}

}  // namespace
}  // namespace scape::server
