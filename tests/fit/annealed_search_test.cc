#include "core/fit/annealed_search.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/util/fork_join_team.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

SearchSpace Box(int d, double half_width, double start, double stddev) {
  SearchSpace s;
  s.lower = Eigen::VectorXd::Constant(d, -half_width);
  s.upper = Eigen::VectorXd::Constant(d, half_width);
  s.mean = Eigen::VectorXd::Constant(d, start);
  s.stddev = Eigen::VectorXd::Constant(d, stddev);
  return s;
}

// A narrow anisotropic bowl around a known minimum.
double Bowl(const Eigen::VectorXd& x) {
  double c = 0;
  for (int i = 0; i < x.size(); ++i) c += (i + 1) * std::pow(x[i] - 0.1 * (i - 2), 2);
  return 50 * c;
}

TEST(AnnealedSearch, FindsTheMinimumOfABowl) {
  AnnealedSearchOptions o;
  o.particles = 150;
  o.layers = 12;
  auto r = AnnealedSearch(Bowl, Box(6, 2.0, 0.5, 0.5), o);
  ASSERT_TRUE(r.ok()) << r.status();
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(r->best[i], 0.1 * (i - 2), 0.05) << i;
  // From a start costing ~165, within 0.5 after 12 layers.
  EXPECT_LT(r->best_cost, 0.5);
  EXPECT_EQ(r->evaluations, 150 * 12);
  ASSERT_EQ(r->layers.size(), 12u);
  // β keeps about half of the particles effective, and grows as the particles concentrate.
  for (const SearchLayer& l : r->layers) EXPECT_NEAR(l.effective_sample_size, 75.0, 2.0);
  EXPECT_GT(r->layers.back().beta, 10 * r->layers.front().beta);
  EXPECT_LE(r->layers.back().best_cost, r->layers.front().best_cost);
  EXPECT_FALSE(r->stopped);
}

TEST(AnnealedSearch, EscapesALocalMinimumThatPlainDescentWouldTake) {
  // A shallow well at x = −1 next to the deep one at x = 1.5 (1-D, as for a heading).
  const auto cost = [](const Eigen::VectorXd& x) {
    return 3.0 - 1.0 * std::exp(-20 * std::pow(x[0] + 1, 2)) -
           3.0 * std::exp(-8 * std::pow(x[0] - 1.5, 2));
  };
  AnnealedSearchOptions o;
  o.particles = 100;
  o.layers = 8;
  auto r = AnnealedSearch(cost, Box(1, 3.0, -1.0, 1.5), o);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->best[0], 1.5, 0.05);
}

TEST(AnnealedSearch, RespectsTheBounds) {
  SearchSpace s = Box(3, 1.0, 0.0, 0.5);
  const auto cost = [](const Eigen::VectorXd& x) {
    return (x - Eigen::Vector3d(3, -3, 0.2)).squaredNorm();
  };
  std::atomic<int> outside{0};
  const auto checked = [&](const Eigen::VectorXd& x) {
    if ((x.array() < -1).any() || (x.array() > 1).any()) ++outside;
    return cost(x);
  };
  AnnealedSearchOptions o;
  auto r = AnnealedSearch(checked, s, o);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(outside.load(), 0);
  EXPECT_NEAR(r->best[0], 1.0, 0.02);
  EXPECT_NEAR(r->best[1], -1.0, 0.02);
  EXPECT_NEAR(r->best[2], 0.2, 0.05);
}

TEST(AnnealedSearch, IsDeterministicForASeedWhateverTheThreads) {
  AnnealedSearchOptions o;
  o.particles = 64;
  o.layers = 5;
  o.seed = 9;
  auto a = AnnealedSearch(Bowl, Box(4, 2.0, 0.3, 0.4), o);
  o.threads = 2;
  auto b = AnnealedSearch(Bowl, Box(4, 2.0, 0.3, 0.4), o);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->best, b->best);
  EXPECT_EQ(a->best_cost, b->best_cost);
  // On a team that outlives the call, twice in a row: the same answer.
  ForkJoinTeam team(3);
  for (int rep = 0; rep < 2; ++rep) {
    auto p = AnnealedSearch(Bowl, Box(4, 2.0, 0.3, 0.4), o, nullptr, &team);
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(a->best, p->best);
  }
  o.seed = 10;
  auto c = AnnealedSearch(Bowl, Box(4, 2.0, 0.3, 0.4), o);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->best, c->best);
  // A team with fewer threads than asked for is refused.
  ForkJoinTeam small(1);
  EXPECT_THAT(
      std::string(
          AnnealedSearch(Bowl, Box(4, 2.0, 0.3, 0.4), o, nullptr, &small).status().message()),
      HasSubstr("a team of 1 threads for 2"));
}

TEST(AnnealedSearch, CancellationAndTimeBudgetStopBetweenEvaluations) {
  std::atomic<bool> cancel{false};
  std::atomic<int> calls{0};
  const auto cost = [&](const Eigen::VectorXd& x) {
    if (++calls == 250) cancel = true;
    return Bowl(x);
  };
  AnnealedSearchOptions o;
  o.particles = 100;
  o.layers = 10;
  o.threads = 2;
  auto r = AnnealedSearch(cost, Box(6, 2.0, 0.5, 0.5), o, &cancel);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->stopped);
  EXPECT_LE(r->evaluations, 252);
  EXPECT_GE(r->evaluations, 250);
  EXPECT_TRUE(std::isfinite(r->best_cost));

  const auto slow = [](const Eigen::VectorXd& x) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return Bowl(x);
  };
  o.threads = 1;
  o.time_budget_s = 0.05;
  auto t = AnnealedSearch(slow, Box(6, 2.0, 0.5, 0.5), o);
  ASSERT_TRUE(t.ok());
  EXPECT_TRUE(t->stopped);
  EXPECT_LT(t->evaluations, 1000);
}

TEST(AnnealedSearch, RejectsBadInput) {
  AnnealedSearchOptions o;
  o.survival = 1.0;
  EXPECT_THAT(std::string(AnnealedSearch(Bowl, Box(2, 1, 0, 1), o).status().message()),
              HasSubstr("survival"));
  SearchSpace s = Box(2, 1, 0, 1);
  s.stddev[1] = 0;
  EXPECT_THAT(std::string(AnnealedSearch(Bowl, s, {}).status().message()),
              HasSubstr("dimension 1"));
  const auto nan = [](const Eigen::VectorXd&) { return std::nan(""); };
  EXPECT_THAT(std::string(AnnealedSearch(nan, Box(2, 1, 0, 1), {}).status().message()),
              HasSubstr("non-finite"));
}

}  // namespace
}  // namespace scape
