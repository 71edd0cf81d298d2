#pragma once

// Annealed importance sampling over a parameter vector (seed: scape-shape-and-pose-from-images §4,
// after Deutscher et al.'s annealed particle filter). Each layer m draws N particles from a
// Gaussian fitted to the previous layer's weighted particles (the first from the given initial
// Gaussian), clamps them into the bounds, evaluates their costs c_i = −log p(I | s_i) − log p(s_i)
// and weights them by p^β_m = exp(−β_m (c_i − min c)), with β_m chosen by bisection so that the
// effective sample size (Σw)² / Σw² is `survival`·N. The proposal's covariance is the weighted
// covariance times `spread` (which shrinks it as the weights concentrate). The best particle ever
// seen is the result. The search knows nothing about bodies: the cost function maps a vector to a
// cost.
//
// Deterministic for a seed: every particle is drawn before any is evaluated, so the thread count
// changes only the time. Cancellation and the time budget are checked between evaluations; a
// stopped search returns the best particle so far.

#include <atomic>
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace scape {

class ForkJoinTeam;

// The summary of one layer of the search.
struct SearchLayer {
  double beta = 0;       // the layer's annealing exponent
  double best_cost = 0;  // lowest cost among its particles
  double effective_sample_size = 0;
};

// How the search runs.
struct AnnealedSearchOptions {
  int particles = 200;    // per layer, >= 4
  int layers = 10;        // >= 1
  double survival = 0.5;  // target effective sample size as a fraction of `particles`, (0, 1)
  double spread = 1.0;    // proposal covariance = spread · weighted covariance, > 0
  // Floor of each proposal standard deviation, as a fraction of the initial one (keeps the search
  // from collapsing onto one particle), >= 0.
  double min_stddev_fraction = 0.02;
  int threads = 1;           // evaluating threads, >= 1
  double time_budget_s = 0;  // stop after this many seconds (0: no budget), >= 0
  uint64_t seed = 1;
  // Called after each finished layer with its index, its summary and the evaluations so far (from
  // the thread that called AnnealedSearch). May be empty.
  std::function<void(int, const SearchLayer&, int64_t)> on_layer;
  // InvalidArgument naming the first field out of its range.
  absl::Status Validate() const;
};

// The space searched: box bounds (±infinity for none) and the first layer's Gaussian.
struct SearchSpace {
  Eigen::VectorXd lower, upper;  // D, lower <= upper
  Eigen::VectorXd mean, stddev;  // D, the initial proposal; stddev > 0
  // InvalidArgument naming the first dimension whose bounds or proposal are bad.
  absl::Status Validate() const;
};

// The result of AnnealedSearch.
struct SearchResult {
  Eigen::VectorXd best;  // lowest-cost particle seen
  double best_cost = 0;
  Eigen::VectorXd mean;    // weighted mean of the last layer
  Eigen::VectorXd stddev;  // per-dimension standard deviation of the next proposal (to chain
                           // searches, e.g. coarse to fine)
  int64_t evaluations = 0;
  std::vector<SearchLayer> layers;
  bool stopped = false;  // cancelled or out of time before all layers ran
};

// The cost of one particle (lower is better); called concurrently from `threads` threads.
using SearchCost = std::function<double(const Eigen::VectorXd&)>;

// Runs the search. `cancel` (may be null) stops it when set. The evaluations run on `team`, which
// must have at least `options.threads` threads; null: threads started for this call. Errors:
// invalid options or space, a team too small, a non-finite cost.
absl::StatusOr<SearchResult> AnnealedSearch(const SearchCost& cost, const SearchSpace& space,
                                            const AnnealedSearchOptions& options,
                                            const std::atomic<bool>* cancel = nullptr,
                                            ForkJoinTeam* team = nullptr);

}  // namespace scape
