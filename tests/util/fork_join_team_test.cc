#include "core/util/fork_join_team.h"

#include <atomic>
#include <set>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace scape {
namespace {

TEST(ForkJoinTeam, RunsEachWorkerOnceWithTheCallerAsWorkerZero) {
  ForkJoinTeam team(3);
  EXPECT_EQ(team.size(), 3);
  std::vector<std::atomic<int>> calls(3);
  std::vector<std::thread::id> ids(3);
  team.Run(3, [&](int w) {
    ++calls[w];
    ids[w] = std::this_thread::get_id();
  });
  for (int w = 0; w < 3; ++w) EXPECT_EQ(calls[w].load(), 1) << "worker " << w;
  EXPECT_EQ(ids[0], std::this_thread::get_id());
  EXPECT_EQ(std::set<std::thread::id>(ids.begin(), ids.end()).size(), 3u);
}

TEST(ForkJoinTeam, KeepsItsThreadsFromBatchToBatch) {
  ForkJoinTeam team(2);
  std::thread::id first;
  team.Run(2, [&](int w) {
    if (w == 1) first = std::this_thread::get_id();
  });
  int64_t sum = 0;
  std::atomic<int> other_thread{0};
  for (int batch = 0; batch < 2000; ++batch) {
    std::atomic<int> seen{0};
    team.Run(2, [&](int w) {
      seen += w + 1;
      if (w == 1 && std::this_thread::get_id() != first) ++other_thread;
    });
    sum += seen;
  }
  EXPECT_EQ(sum, 2000 * 3);  // every batch ran both workers to the end before Run returned
  EXPECT_EQ(other_thread.load(), 0);
}

TEST(ForkJoinTeam, ClampsTheWorkersToTheTeam) {
  ForkJoinTeam team(2);
  std::atomic<int> calls{0};
  team.Run(5, [&](int w) {
    EXPECT_LT(w, 2);
    ++calls;
  });
  EXPECT_EQ(calls.load(), 2);
  team.Run(1, [&](int w) {
    EXPECT_EQ(w, 0);
    ++calls;
  });
  team.Run(0, [&](int) { ++calls; });
  EXPECT_EQ(calls.load(), 4);

  ForkJoinTeam alone(1);
  EXPECT_EQ(alone.size(), 1);
  std::thread::id id;
  alone.Run(4, [&](int) { id = std::this_thread::get_id(); });
  EXPECT_EQ(id, std::this_thread::get_id());
}

}  // namespace
}  // namespace scape
