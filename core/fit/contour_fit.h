#pragma once

// Local optimization of a body on the silhouettes' outlines (seed: scape-shape-and-pose-from-images
// §5, Eq. 5, with its two terms taken on the outlines instead of over the pixels): a
// Levenberg–Marquardt search over the search vector that minimizes, per observed view,
//   a · mean over the body's outline points p_i of ρ(SDF_I(p_i))          (the body onto the image)
//   + (1 − a) · mean over the image's outline points q of ρ(n_q · (p(q) − q))  (the image onto the
//   body)
// scaled by the outline's length over the view's pixels and averaged over views, plus
// prior_weight times the fit's negative log prior. SDF_I is the signed distance to the observed
// outline (pixels), p(q) the body outline point nearest to q, n_q the observed outline's normal, ρ
// the Huber loss. For small offsets d of the whole outline this is ½·L·d²/|I|, which is what Eq. 5
// charges (a = ½), so the prior weighs the same against it.
//
// The body's outline points are the vertices on the mesh's contour generator in a view (an edge
// between a face turned towards the camera and one turned away) whose projection lies on the
// boundary of the rendered silhouette (so a contour hidden inside the silhouette does not count).
// Their Jacobians come from the parts' rigid motions: a vertex follows the parts of its faces
// (weighted by how many of them), a joint's DOF turns every part below it about the joint's
// synthesized position, the root's translation moves all; the shape coefficients' columns are
// finite differences of the synthesized mesh. The search runs in rounds: each synthesizes the body
// once, takes Levenberg–Marquardt steps on that body moved as the Jacobian models it (the parts'
// rigid motions blended by the vertex weights, plus the shape's columns: no synthesis per step)
// with the round's outline vertices (no rendering per step), then synthesizes and renders the
// round's answer and keeps it only when it lowers the energy. Every energy is recomputed with
// fresh correspondences to the observed outline, and each round's answer with fresh outline
// vertices, so the approximations cost iterations, not correctness.

#include <functional>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/fit/hypothesis_evaluator.h"
#include "core/fit/parameter_layout.h"
#include "core/util/fork_join_team.h"

namespace scape {

struct ContourFitOptions {
  // Levenberg–Marquardt iterations in all (accepted or not), >= 0, in rounds of at most
  // `round_iterations` (>= 1), each on one synthesized body and its outline vertices (see the top
  // of this file).
  int iterations = 24;
  int round_iterations = 6;
  double huber_px = 1.5;       // ρ's quadratic zone, pixels of the camera, > 0
  double max_distance_px = 40;  // residuals are capped here (no pull from farther), pixels, > huber_px
  double a = 0.5;              // weight of the body-onto-image term, in (0, 1)
  // Stops once an accepted step lowers the energy by less than this fraction of it, >= 0.
  double min_relative_decrease = 2e-3;
  // Gives up after a round whose energy is still above this (a start that is not going to beat
  // the answer it competes with).
  double give_up_above = std::numeric_limits<double>::infinity();
  double shape_step = 0.05;  // finite-difference step of the shape coefficients, units of σ, > 0
  // InvalidArgument naming the first field out of its range.
  absl::Status Validate() const;
};

// A prior on the search vector made of independent quadratics: ½ Σ_i h_i (x_i − c_i)² (h_i >= 0).
struct DiagonalPrior {
  Eigen::VectorXd hessian, centre;  // the search vector's size each
};

struct ContourFitResult {
  Eigen::VectorXd x;          // the answer, inside the bounds
  double energy = 0;          // the energy (above) at the answer
  double start_energy = 0;    // at the start
  int iterations = 0;         // iterations run
  int accepted = 0;           // of those, steps that lowered the energy in a kept round
  int64_t syntheses = 0;      // bodies synthesized (the shape's finite differences included)
  bool stopped = false;       // out of time or cancelled
};

// Minimizes the energy over the `free` dimensions of x (others held) inside [lower, upper],
// starting at x. The observations are those set on `evaluator` (its outlines at the camera's
// resolution); the renderer is the evaluator's. `team` (threads >= 1) renders the views and
// synthesizes the shape's finite differences in parallel. Errors: sizes that do not fit the
// layout, a failed synthesis or rendering, no observations.
absl::StatusOr<ContourFitResult> FitContours(const HypothesisEvaluator& evaluator,
                                             const ParameterLayout& layout, Eigen::VectorXd x,
                                             const std::vector<int>& free,
                                             const Eigen::VectorXd& lower,
                                             const Eigen::VectorXd& upper,
                                             const DiagonalPrior& prior, double prior_weight,
                                             const ContourFitOptions& options,
                                             const std::function<bool()>& out_of_time,
                                             ForkJoinTeam* team);

}  // namespace scape
