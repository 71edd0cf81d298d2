#include "core/fit/mesh_registration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include <Eigen/Cholesky>

#include "absl/strings/str_cat.h"
#include "core/fit/body_fitter.h"
#include "core/util/status_macros.h"

namespace scape {

absl::Status MeshRegistrationOptions::Validate() const {
  if (betas < 0) return absl::InvalidArgumentError("MeshRegistrationOptions.betas must be >= 0");
  if (iterations < 1)
    return absl::InvalidArgumentError("MeshRegistrationOptions.iterations must be >= 1");
  if (threads < 1)
    return absl::InvalidArgumentError("MeshRegistrationOptions.threads must be >= 1");
  if (!(tolerance_m >= 0))
    return absl::InvalidArgumentError("MeshRegistrationOptions.tolerance_m must be >= 0");
  if (!(point_weight > 0 && point_weight <= 1))
    return absl::InvalidArgumentError("MeshRegistrationOptions.point_weight must be in (0, 1]");
  return absl::OkStatus();
}

absl::StatusOr<MeshRegistrationResult> RegisterToMesh(
    const Synthesizer& synthesizer, const Vertices& target, const BodyParams& start,
    const MeshRegistrationOptions& options, ForkJoinTeam* pool, const Vertices* target_normals) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const ScapeModel& model = synthesizer.model();
  const Skeleton& skel = model.skeleton;
  const int nv = model.NumVertices();
  if (target.rows() != nv)
    return absl::InvalidArgumentError(absl::StrCat("RegisterToMesh: the target has ", target.rows(),
                                                   " vertices, the model ", nv));
  if (!target.allFinite())
    return absl::InvalidArgumentError("RegisterToMesh: the target has non-finite coordinates");
  if (target_normals != nullptr && (target_normals->rows() != nv || !target_normals->allFinite()))
    return absl::InvalidArgumentError(
        absl::StrCat("RegisterToMesh: the target normals have ", target_normals->rows(),
                     " rows or non-finite entries, the model ", nv, " vertices"));
  const int nd = skel.NumPoseDofs();
  if (start.body_pose.size() != nd)
    return absl::InvalidArgumentError(absl::StrCat("RegisterToMesh: the start has ",
                                                   start.body_pose.size(),
                                                   " joint angles, the skeleton ", nd));
  const int nb = std::min<int>(options.betas, model.NumBetas());
  const ParameterLayout layout{nd, nb, {}};
  const int d = layout.Size();

  Eigen::VectorXd lower, upper;
  layout.Bounds(skel, &lower, &upper);

  std::optional<ForkJoinTeam> own;
  SCAPE_ASSIGN_OR_RETURN(ForkJoinTeam * workers,
                         TeamFor(pool, options.threads, &own, "RegisterToMesh"));
  const int threads = std::min(options.threads, d);

  MeshRegistrationResult out;
  const Eigen::Map<const Eigen::VectorXd> t(target.data(), 3 * nv);
  // The residual vector of a body's vertices: their offsets from the target's, flattened row by
  // row (3·#V); with normals, each vertex's plane distance first (#V), then the weighted offsets.
  const bool planes = target_normals != nullptr;
  const double pw = planes ? options.point_weight : 1.0;
  auto residual_of = [&](const Vertices& v) {
    const Eigen::VectorXd offset = Eigen::Map<const Eigen::VectorXd>(v.data(), 3 * nv) - t;
    if (!planes) return offset;
    Eigen::VectorXd r(4 * nv);
    for (int i = 0; i < nv; ++i) r[i] = target_normals->row(i).dot(offset.segment<3>(3 * i));
    r.tail(3 * nv) = pw * offset;
    return r;
  };
  auto residual = [&](const Eigen::VectorXd& x, Eigen::VectorXd* r) -> absl::Status {
    BodyMesh body;
    SCAPE_RETURN_IF_ERROR(synthesizer.Synthesize(layout.FromVector(x), &body));
    *r = residual_of(body.vertices);
    ++out.syntheses;
    return absl::OkStatus();
  };
  // Point-to-point figures from a residual vector.
  auto offsets = [&](const Eigen::VectorXd& r) -> Eigen::VectorXd {
    return planes ? Eigen::VectorXd(r.tail(3 * nv) / std::max(pw, 1e-12)) : r;
  };
  auto rms = [&](const Eigen::VectorXd& r) { return std::sqrt(offsets(r).squaredNorm() / nv); };

  Eigen::VectorXd x = layout.ToVector(start).cwiseMax(lower).cwiseMin(upper);
  Eigen::VectorXd r;
  SCAPE_RETURN_IF_ERROR(residual(x, &r));
  out.start_rms_m = rms(r);
  double cost = r.squaredNorm();

  constexpr double kStep = 1e-6;  // forward-difference step: metres, radians, σ
  Eigen::MatrixXd jacobian(planes ? 4 * nv : 3 * nv, d);
  std::vector<absl::Status> column_status(threads);
  // Levenberg–Marquardt written out rather than Ceres's: parameters held at a bound leave the
  // step here (an active set), where Ceres projects full steps onto the bounds, which converges
  // more slowly and less far for a body at its joint limits.
  double lambda = 1e-3;
  for (int it = 0; it < options.iterations; ++it) {
    // Jacobian columns, spread over the threads (each its own synthesis scratch).
    workers->Run(threads, [&](int w) {
      BodyMesh body;
      for (int c = w; c < d; c += threads) {
        Eigen::VectorXd xc = x;
        // Step inward at an upper bound so that the body stays inside the limits.
        const double h = xc[c] + kStep > upper[c] ? -kStep : kStep;
        xc[c] += h;
        const absl::Status s = synthesizer.Synthesize(layout.FromVector(xc), &body);
        if (!s.ok()) {
          column_status[w] = s;
          return;
        }
        jacobian.col(c) = (residual_of(body.vertices) - r) / h;
      }
    });
    for (const absl::Status& s : column_status) SCAPE_RETURN_IF_ERROR(s);
    out.syntheses += d;
    const Eigen::MatrixXd a = jacobian.transpose() * jacobian;
    const Eigen::VectorXd g = jacobian.transpose() * r;
    // Parameters held at a bound that the gradient pushes past it stay out of the step.
    std::vector<int> free;
    for (int i = 0; i < d; ++i) {
      const bool held = (x[i] <= lower[i] && g[i] > 0) || (x[i] >= upper[i] && g[i] < 0);
      if (!held) free.push_back(i);
    }
    const int nf = static_cast<int>(free.size());
    Eigen::MatrixXd af(nf, nf);
    Eigen::VectorXd gf(nf);
    for (int i = 0; i < nf; ++i) {
      gf[i] = g[free[i]];
      for (int k = 0; k < nf; ++k) af(i, k) = a(free[i], free[k]);
    }
    const double floor = 1e-12 * std::max(1.0, af.diagonal().maxCoeff());
    bool accepted = false;
    const double before = std::sqrt(cost / nv);
    for (int attempt = 0; attempt < 12 && !accepted; ++attempt) {
      Eigen::MatrixXd m = af;
      m.diagonal().array() += lambda * af.diagonal().array() + floor;
      const Eigen::VectorXd step = m.ldlt().solve(-gf);
      Eigen::VectorXd xn = x;
      for (int i = 0; i < nf; ++i) xn[free[i]] += step[i];
      xn = xn.cwiseMax(lower).cwiseMin(upper);
      Eigen::VectorXd rn;
      SCAPE_RETURN_IF_ERROR(residual(xn, &rn));
      const double cn = rn.squaredNorm();
      if (cn < cost) {
        x = std::move(xn);
        r = std::move(rn);
        cost = cn;
        lambda = std::max(lambda / 3, 1e-9);
        accepted = true;
      } else {
        lambda *= 4;
      }
    }
    out.iterations = it + 1;
    if (!accepted || before - std::sqrt(cost / nv) < options.tolerance_m) break;
  }
  out.params = layout.FromVector(x);
  out.rms_m = rms(r);
  double sum = 0;
  const Eigen::VectorXd off = offsets(r);
  for (int v = 0; v < nv; ++v) sum += off.segment<3>(3 * v).norm();
  out.mean_m = sum / nv;
  return out;
}

}  // namespace scape
