#include "core/fit/annealed_search.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <random>

#include <Eigen/Cholesky>

#include "absl/strings/str_cat.h"
#include "core/util/fork_join_team.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

using Clock = std::chrono::steady_clock;

double EffectiveSampleSize(const Eigen::VectorXd& w) {
  const double s = w.sum(), s2 = w.squaredNorm();
  return s2 > 0 ? s * s / s2 : 0.0;
}

// Weights exp(−β (c − min c)) for the given β.
Eigen::VectorXd Weights(const Eigen::VectorXd& costs, double beta) {
  const double lo = costs.minCoeff();
  return (-beta * (costs.array() - lo)).exp().matrix();
}

// β with ESS(β) ≈ target: the ESS falls from N at β = 0 towards 1 as β grows.
double ChooseBeta(const Eigen::VectorXd& costs, double target) {
  const double spread = costs.maxCoeff() - costs.minCoeff();
  if (!(spread > 0)) return 0.0;
  double lo = 0, hi = 1.0 / spread;
  while (EffectiveSampleSize(Weights(costs, hi)) > target && hi < 1e12 / spread) hi *= 2;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (EffectiveSampleSize(Weights(costs, mid)) > target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

absl::Status AnnealedSearchOptions::Validate() const {
  if (particles < 4)
    return absl::InvalidArgumentError("AnnealedSearchOptions.particles must be >= 4");
  if (layers < 1) return absl::InvalidArgumentError("AnnealedSearchOptions.layers must be >= 1");
  if (!(survival > 0 && survival < 1))
    return absl::InvalidArgumentError("AnnealedSearchOptions.survival must be in (0, 1)");
  if (!(spread > 0)) return absl::InvalidArgumentError("AnnealedSearchOptions.spread must be > 0");
  if (!(min_stddev_fraction >= 0))
    return absl::InvalidArgumentError("AnnealedSearchOptions.min_stddev_fraction must be >= 0");
  if (threads < 1) return absl::InvalidArgumentError("AnnealedSearchOptions.threads must be >= 1");
  if (!(time_budget_s >= 0))
    return absl::InvalidArgumentError("AnnealedSearchOptions.time_budget_s must be >= 0");
  return absl::OkStatus();
}

absl::Status SearchSpace::Validate() const {
  const auto d = mean.size();
  if (d == 0) return absl::InvalidArgumentError("SearchSpace: no dimensions");
  if (lower.size() != d || upper.size() != d || stddev.size() != d)
    return absl::InvalidArgumentError(
        absl::StrCat("SearchSpace: lower, upper, mean and stddev must all have ", d, " entries"));
  for (int i = 0; i < d; ++i) {
    if (!(lower[i] <= upper[i]))
      return absl::InvalidArgumentError(
          absl::StrCat("SearchSpace: dimension ", i, ": lower > upper"));
    if (!std::isfinite(mean[i]) || !(stddev[i] > 0) || !std::isfinite(stddev[i]))
      return absl::InvalidArgumentError(absl::StrCat(
          "SearchSpace: dimension ", i, ": mean must be finite and stddev finite and > 0"));
  }
  return absl::OkStatus();
}

absl::StatusOr<SearchResult> AnnealedSearch(const SearchCost& cost, const SearchSpace& space,
                                            const AnnealedSearchOptions& o,
                                            const std::atomic<bool>* cancel, ForkJoinTeam* team) {
  SCAPE_RETURN_IF_ERROR(o.Validate());
  SCAPE_RETURN_IF_ERROR(space.Validate());
  std::optional<ForkJoinTeam> own;
  SCAPE_ASSIGN_OR_RETURN(team, TeamFor(team, o.threads, &own, "search"));
  const auto start = Clock::now();
  const auto out_of_time = [&] {
    if (cancel != nullptr && cancel->load(std::memory_order_relaxed)) return true;
    return o.time_budget_s > 0 &&
           std::chrono::duration<double>(Clock::now() - start).count() > o.time_budget_s;
  };
  const int d = static_cast<int>(space.mean.size()), n = o.particles;
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> n01;
  const Eigen::VectorXd min_stddev = o.min_stddev_fraction * space.stddev;

  SearchResult result;
  result.best = space.mean.cwiseMax(space.lower).cwiseMin(space.upper);
  result.best_cost = std::numeric_limits<double>::infinity();
  Eigen::VectorXd mean = space.mean;
  Eigen::MatrixXd chol = space.stddev.asDiagonal();  // proposal = mean + chol · z
  Eigen::MatrixXd particles(d, n);
  Eigen::VectorXd costs(n);
  for (int layer = 0; layer < o.layers; ++layer) {
    // Draw every particle first (determinism), clamped into the bounds; the best so far is kept.
    for (int i = 0; i < n; ++i) {
      Eigen::VectorXd z(d);
      for (int k = 0; k < d; ++k) z[k] = n01(rng);
      particles.col(i) = (mean + chol * z).cwiseMax(space.lower).cwiseMin(space.upper);
    }
    // Elitism: the initial mean, then the best so far, is always one of the particles.
    particles.col(0) = result.best;
    // Evaluate on the team; a worker stops at the first cancellation or timeout.
    std::atomic<int> next{0};
    std::atomic<bool> stop{false}, bad{false};
    std::vector<char> done(n, 0);
    team->Run(o.threads, [&](int) {
      for (int i = next++; i < n; i = next++) {
        if (stop.load(std::memory_order_relaxed) || out_of_time()) {
          stop = true;
          return;
        }
        costs[i] = cost(particles.col(i));
        if (!std::isfinite(costs[i])) bad = true;
        done[i] = 1;
      }
    });
    if (bad)
      return absl::InvalidArgumentError(absl::StrCat("search: a non-finite cost in layer ", layer));
    result.evaluations += std::count(done.begin(), done.end(), 1);
    if (stop) {
      // Keep what the finished evaluations found.
      for (int i = 0; i < n; ++i) {
        if (done[i] && costs[i] < result.best_cost) {
          result.best_cost = costs[i];
          result.best = particles.col(i);
        }
      }
      result.stopped = true;
      break;
    }
    int best_i = 0;
    costs.minCoeff(&best_i);
    if (costs[best_i] < result.best_cost) {
      result.best_cost = costs[best_i];
      result.best = particles.col(best_i);
    }
    // Anneal: weights with the β that keeps `survival`·N effective particles.
    SearchLayer info;
    info.beta = ChooseBeta(costs, o.survival * n);
    Eigen::VectorXd w = Weights(costs, info.beta);
    info.effective_sample_size = EffectiveSampleSize(w);
    info.best_cost = costs[best_i];
    result.layers.push_back(info);
    if (o.on_layer) o.on_layer(layer, info, result.evaluations);
    w /= w.sum();
    // The next proposal: the weighted mean and covariance, spread, with a floor per dimension.
    mean = particles * w;
    const Eigen::MatrixXd centred = particles.colwise() - mean;
    Eigen::MatrixXd cov = o.spread * (centred * w.asDiagonal() * centred.transpose());
    for (int k = 0; k < d; ++k)
      cov(k, k) = std::max(cov(k, k), min_stddev[k] * min_stddev[k]) + 1e-18;
    Eigen::LLT<Eigen::MatrixXd> llt(cov);
    if (llt.info() == Eigen::Success) {
      chol = llt.matrixL();
    } else {
      chol = cov.diagonal().cwiseSqrt().asDiagonal();
    }
    result.mean = mean;
  }
  if (result.mean.size() == 0) result.mean = mean;
  result.stddev = (chol * chol.transpose()).diagonal().cwiseSqrt();
  return result;
}

}  // namespace scape
