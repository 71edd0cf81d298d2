// Fit admission: at most `max` slots held at once, Release frees one and calls the release
// callback outside the slots' lock.

#include "server/fit_slots.h"

#include <atomic>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace scape::server {
namespace {

TEST(FitSlots, AdmitsUpToMaxAndReleaseFreesOne) {
  FitSlots slots(2);
  EXPECT_EQ(slots.max(), 2);
  EXPECT_EQ(slots.in_use(), 0);
  EXPECT_TRUE(slots.TryAcquire());
  EXPECT_TRUE(slots.TryAcquire());
  EXPECT_EQ(slots.in_use(), 2);
  EXPECT_FALSE(slots.TryAcquire());
  EXPECT_EQ(slots.in_use(), 2);  // a refusal holds nothing
  slots.Release();
  EXPECT_EQ(slots.in_use(), 1);
  EXPECT_TRUE(slots.TryAcquire());
  EXPECT_FALSE(slots.TryAcquire());
}

TEST(FitSlots, ReleaseCallsTheCallbackWhichMayTakeTheFreedSlot) {
  FitSlots slots(1);
  int calls = 0;
  bool took = false;
  // The callback runs outside the lock: it can acquire (as the job queue does) without deadlock.
  slots.set_on_release([&] {
    ++calls;
    took = slots.TryAcquire();
  });
  ASSERT_TRUE(slots.TryAcquire());
  slots.Release();
  EXPECT_EQ(calls, 1);
  EXPECT_TRUE(took);
  EXPECT_EQ(slots.in_use(), 1);
  EXPECT_FALSE(slots.TryAcquire());
  slots.set_on_release(nullptr);
  slots.Release();
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(slots.in_use(), 0);
}

TEST(FitSlots, NeverAdmitsMoreThanMaxAcrossThreads) {
  constexpr int kMax = 3;
  FitSlots slots(kMax);
  std::atomic<int> held{0}, most{0}, admitted{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&] {
      for (int i = 0; i < 2000; ++i) {
        if (!slots.TryAcquire()) continue;
        admitted.fetch_add(1);
        const int now = held.fetch_add(1) + 1;
        for (int m = most.load(); now > m && !most.compare_exchange_weak(m, now);) {
        }
        held.fetch_sub(1);
        slots.Release();
      }
    });
  for (std::thread& t : threads) t.join();
  EXPECT_GT(admitted.load(), 0);
  EXPECT_LE(most.load(), kMax);
  EXPECT_EQ(slots.in_use(), 0);
}

}  // namespace
}  // namespace scape::server
