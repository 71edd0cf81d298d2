#include "core/measure/shape_controls.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <random>

#include <Eigen/Dense>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/geometry/mesh_ops.h"
#include "core/util/parallel_for.h"
#include "core/util/status_macros.h"

namespace scape {
namespace {

enum Control {
  kHeight,
  kWeight,
  kArmLength,
  kLegLength,
  kShoulderWidth,
  kChestGirth,
  kWaistGirth,
  kHipGirth,
  kNumControls
};

absl::Status Invalid(const std::string& message) {
  return absl::InvalidArgumentError(absl::StrCat("shape controls: ", message));
}

// The known control names, for messages.
std::string Names() {
  std::vector<std::string> names;
  for (const ShapeControlSpec& s : ShapeControlSpecs()) names.push_back(s.name);
  return absl::StrJoin(names, ", ");
}

int ControlIndex(const std::string& name) {
  const auto& specs = ShapeControlSpecs();
  for (size_t i = 0; i < specs.size(); ++i)
    if (name == specs[i].name) return static_cast<int>(i);
  return -1;
}

// Least squares A (cols(Y) by cols(X)) of Y ≈ X·Aᵀ, with `ridge` on every column of X but the
// first (the constant).
Eigen::MatrixXd Regress(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y, double ridge) {
  Eigen::MatrixXd normal = x.transpose() * x;
  for (Eigen::Index i = 1; i < normal.rows(); ++i) normal(i, i) += ridge * x.rows();
  return normal.ldlt().solve(x.transpose() * y).transpose();
}

// [1; z_inputs] of standardized controls.
Eigen::VectorXd Features(const Eigen::VectorXd& z, const std::vector<int>& inputs) {
  Eigen::VectorXd f(1 + inputs.size());
  f[0] = 1;
  for (size_t i = 0; i < inputs.size(); ++i) f[1 + i] = z[inputs[i]];
  return f;
}

}  // namespace

const std::vector<ShapeControlSpec>& ShapeControlSpecs() {
  // The names are ScapeModel's ShapeControlNames(), which a model's maps must use.
  static const std::vector<ShapeControlSpec> specs = [] {
    const char* units[kNumControls] = {"m", "kg", "m", "m", "m", "m", "m", "m"};
    std::vector<ShapeControlSpec> out;
    for (int c = 0; c < kNumControls; ++c)
      out.push_back({ShapeControlNames()[c].c_str(), units[c]});
    return out;
  }();
  return specs;
}

Eigen::VectorXd ControlValues(const BodyMeasurements& m) {
  Eigen::VectorXd v(kNumControls);
  v[kHeight] = m.height;
  v[kWeight] = kBodyDensity * m.volume;
  v[kArmLength] = m.arm_length;
  v[kLegLength] = m.leg_length;
  v[kShoulderWidth] = m.shoulder_width;
  v[kChestGirth] = m.chest_girth;
  v[kWaistGirth] = m.waist_girth;
  v[kHipGirth] = m.hip_girth;
  return v;
}

absl::StatusOr<std::vector<std::vector<int>>> PartControlInputs(const Skeleton& skeleton) {
  std::vector<std::vector<int>> out;
  for (const Joint& j : skeleton.joints()) {
    std::string name = j.name;
    if (name.rfind("l_", 0) == 0 || name.rfind("r_", 0) == 0) name = name.substr(2);
    if (name == "head") {
      out.push_back({kHeight, kWeight});
    } else if (name == "chest") {
      out.push_back({kHeight, kWeight, kShoulderWidth, kChestGirth, kWaistGirth});
    } else if (name == "pelvis") {
      out.push_back({kHeight, kWeight, kLegLength, kWaistGirth, kHipGirth});
    } else if (name == "upper_arm" || name == "forearm" || name == "hand") {
      out.push_back({kHeight, kWeight, kArmLength});
    } else if (name == "thigh") {
      out.push_back({kHeight, kWeight, kLegLength, kHipGirth});
    } else if (name == "shin" || name == "foot") {
      out.push_back({kHeight, kWeight, kLegLength});
    } else {
      return Invalid(absl::StrCat("part '", j.name,
                                  "' is not one of the human skeleton's (the controls need it)"));
    }
  }
  return out;
}

absl::Status ShapeControlOptions::Validate() const {
  if (samples < 4 * kNumControls)
    return Invalid(absl::StrCat("samples must be >= ", 4 * kNumControls));
  if (!(clip > 0 && clip <= 4)) return Invalid("clip must be in (0, 4] standard deviations");
  if (!(ridge >= 0) || !std::isfinite(ridge)) return Invalid("ridge must be >= 0");
  if (threads < 1) return Invalid("threads must be >= 1");
  return absl::OkStatus();
}

absl::StatusOr<ShapeControlMaps> LearnShapeControls(const Synthesizer& synthesizer,
                                                    const ShapeControlOptions& options) {
  SCAPE_RETURN_IF_ERROR(options.Validate());
  const ScapeModel& model = synthesizer.model();
  SCAPE_ASSIGN_OR_RETURN(std::vector<std::vector<int>> inputs, PartControlInputs(model.skeleton));
  const int k = model.NumBetas(), n = options.samples;
  if (k == 0) return Invalid("the model has no shape components");
  if (n < 2 * (k + 1))
    return Invalid(
        absl::StrCat("samples must be >= ", 2 * (k + 1), " for a model of ", k, " components"));
  Eigen::MatrixXd betas(n, k);
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> normal;
  for (int i = 0; i < n; ++i)
    for (int b = 0; b < k; ++b) betas(i, b) = std::clamp(normal(rng), -options.clip, options.clip);
  Eigen::MatrixXd theta(n, kNumControls);
  std::vector<absl::Status> status(n);
  ParallelFor(n, options.threads, [&](int i) {
    const absl::StatusOr<BodyMeasurements> m =
        MeasureBody(synthesizer, Eigen::VectorXd(betas.row(i).transpose()));
    if (m.ok()) {
      theta.row(i) = ControlValues(*m).transpose();
    } else {
      status[i] = m.status();
    }
  });
  // Keep the bodies that could be measured (a sample far out may fold an armpit shut).
  std::vector<int> kept;
  for (int i = 0; i < n; ++i)
    if (status[i].ok()) kept.push_back(i);
  if (static_cast<int>(kept.size()) < std::max(4 * kNumControls, 2 * (k + 1))) {
    const auto bad =
        std::find_if(status.begin(), status.end(), [](const absl::Status& s) { return !s.ok(); });
    return Invalid(
        absl::StrCat("only ", kept.size(), " of ", n,
                     " sampled bodies could be measured; the first failure: ", bad->message()));
  }
  const int m = static_cast<int>(kept.size());
  Eigen::MatrixXd b(m, k), t(m, kNumControls);
  for (int i = 0; i < m; ++i) {
    b.row(i) = betas.row(kept[i]);
    t.row(i) = theta.row(kept[i]);
  }
  ShapeControlMaps out;
  for (const ShapeControlSpec& s : ShapeControlSpecs()) out.names.push_back(s.name);
  out.mean = t.colwise().mean().transpose();
  out.stddev = ((t.rowwise() - out.mean.transpose()).colwise().squaredNorm() / (m - 1))
                   .cwiseSqrt()
                   .transpose();
  for (int c = 0; c < kNumControls; ++c) {
    if (!(out.stddev[c] > 1e-9))
      return Invalid(absl::StrCat("'", out.names[c], "' does not vary over the model's shapes"));
  }
  const Eigen::MatrixXd z =
      (t.rowwise() - out.mean.transpose()).array().rowwise() / out.stddev.transpose().array();
  out.correlation = z.transpose() * z / (m - 1);
  const auto design = [&](const std::vector<int>& in) {
    Eigen::MatrixXd x(m, 1 + in.size());
    x.col(0).setOnes();
    for (size_t i = 0; i < in.size(); ++i) x.col(1 + i) = z.col(in[i]);
    return x;
  };
  out.part_inputs = inputs;
  for (const std::vector<int>& in : inputs)
    out.part_map.push_back(Regress(design(in), b, options.ridge));
  std::vector<int> all(kNumControls);
  for (int c = 0; c < kNumControls; ++c) all[c] = c;
  out.unrestricted_map = Regress(design(all), b, options.ridge);
  Eigen::MatrixXd xb(m, 1 + k);
  xb.col(0).setOnes();
  xb.rightCols(k) = b;
  out.measure_map = Regress(xb, t, options.ridge);
  return out;
}

absl::StatusOr<ShapeControlMaps> LearnShapeControls(const ScapeModel& model,
                                                    const ShapeControlOptions& options) {
  auto bare = std::make_shared<ScapeModel>(model);
  bare->controls = ShapeControlMaps();
  SCAPE_ASSIGN_OR_RETURN(const auto synthesizer, Synthesizer::Create(std::move(bare)));
  return LearnShapeControls(*synthesizer, options);
}

BodyParams MapControls(const ShapeControlMaps& maps, const Eigen::VectorXd& z,
                       ControlMapKind kind) {
  BodyParams shape;
  shape.body_pose.resize(0);
  if (kind == ControlMapKind::kUnrestricted) {
    std::vector<int> all(maps.names.size());
    for (size_t c = 0; c < all.size(); ++c) all[c] = static_cast<int>(c);
    shape.betas = maps.unrestricted_map * Features(z, all);
    return shape;
  }
  const int nj = static_cast<int>(maps.part_map.size());
  shape.part_betas.resize(nj, maps.unrestricted_map.rows());
  for (int j = 0; j < nj; ++j)
    shape.part_betas.row(j) = (maps.part_map[j] * Features(z, maps.part_inputs[j])).transpose();
  return shape;
}

absl::StatusOr<std::map<std::string, double>> ParseControlValues(const std::string& text) {
  std::map<std::string, double> out;
  for (absl::string_view item : absl::StrSplit(text, ',', absl::SkipWhitespace())) {
    item = absl::StripAsciiWhitespace(item);
    std::vector<std::string> kv = absl::StrSplit(item, '=');
    for (std::string& part : kv) part = std::string(absl::StripAsciiWhitespace(part));
    if (kv.size() != 2 || kv[0].empty() || kv[1].empty())
      return Invalid(absl::StrCat("'", item, "' is not name=value"));
    if (ControlIndex(kv[0]) < 0)
      return Invalid(absl::StrCat("'", kv[0], "' is not a control (", Names(), ")"));
    char* end = nullptr;
    const double v = std::strtod(kv[1].c_str(), &end);
    if (end == kv[1].c_str() || *end != '\0' || !std::isfinite(v))
      return Invalid(absl::StrCat(kv[0], ": '", kv[1], "' is not a number"));
    if (!out.emplace(kv[0], v).second) return Invalid(absl::StrCat(kv[0], ": given twice"));
  }
  if (out.empty()) return Invalid("no name=value given");
  return out;
}

namespace {

// The standardized request: given controls' z and the mask, checked against the maps.
absl::Status StandardizeRequest(const ShapeControlMaps& maps,
                                const std::map<std::string, double>& values, Eigen::VectorXd* z,
                                std::vector<bool>* given) {
  const int nc = static_cast<int>(maps.names.size());
  *z = Eigen::VectorXd::Zero(nc);
  given->assign(nc, false);
  for (const auto& [name, value] : values) {
    // A model's maps use the specs' names in order (ScapeModel::Validate).
    const int c = ControlIndex(name);
    if (c < 0) return Invalid(absl::StrCat("'", name, "' is not a control (", Names(), ")"));
    if (!std::isfinite(value)) return Invalid(absl::StrCat(name, ": not finite"));
    const double zc = (value - maps.mean[c]) / maps.stddev[c];
    if (std::abs(zc) > 4) {
      return Invalid(absl::StrCat(name, " = ", value, " ", ShapeControlSpecs()[c].unit,
                                  " is outside what the model can make: its bodies' ", name, " is ",
                                  maps.mean[c], " ± ", maps.stddev[c], " (at most 4 ",
                                  "standard deviations away)"));
    }
    (*z)[c] = zc;
    (*given)[c] = true;
  }
  return absl::OkStatus();
}

// z with the controls not given set to their conditional mean given the others.
Eigen::VectorXd Complete(const ShapeControlMaps& maps, const Eigen::VectorXd& z,
                         const std::vector<bool>& given) {
  std::vector<int> g, u;
  for (size_t c = 0; c < given.size(); ++c) (given[c] ? g : u).push_back(static_cast<int>(c));
  Eigen::VectorXd out = z;
  if (g.empty() || u.empty()) return out;
  Eigen::MatrixXd rgg(g.size(), g.size()), rug(u.size(), g.size());
  Eigen::VectorXd zg(g.size());
  for (size_t i = 0; i < g.size(); ++i) {
    zg[i] = z[g[i]];
    for (size_t j = 0; j < g.size(); ++j) rgg(i, j) = maps.correlation(g[i], g[j]);
    for (size_t j = 0; j < u.size(); ++j) rug(j, i) = maps.correlation(u[j], g[i]);
  }
  rgg.diagonal().array() += 1e-6;
  const Eigen::VectorXd zu = rug * rgg.ldlt().solve(zg);
  for (size_t j = 0; j < u.size(); ++j) out[u[j]] = zu[j];
  return out;
}

}  // namespace

absl::StatusOr<ControlledBody> ShapeFromControls(const Synthesizer& synthesizer,
                                                 const ControlRequest& request) {
  const ShapeControlMaps& maps = synthesizer.model().controls;
  if (maps.empty())
    return absl::FailedPreconditionError(
        "shape controls: the model has none (learn them with `scape learn`, or `scape controls`)");
  if (request.max_iterations < 1) return Invalid("max_iterations must be >= 1");
  if (!(request.length_tolerance > 0) || !(request.weight_tolerance > 0))
    return Invalid("tolerances must be > 0");
  Eigen::VectorXd z;
  ControlledBody out;
  SCAPE_RETURN_IF_ERROR(StandardizeRequest(maps, request.values, &z, &out.given));
  const Eigen::VectorXd z_req = Complete(maps, z, out.given);
  out.requested = maps.mean + maps.stddev.cwiseProduct(z_req);
  const int nc = static_cast<int>(maps.names.size());
  Eigen::VectorXd z_in = z_req;
  double best = std::numeric_limits<double>::infinity();
  for (int it = 0; it < request.max_iterations; ++it) {
    const BodyParams shape = MapControls(maps, z_in, request.kind);
    const absl::StatusOr<BodyMeasurements> measured_body = MeasureBody(synthesizer, shape);
    if (!measured_body.ok()) {
      // A correction went where the body cannot be measured (an armpit folded shut): the best
      // body so far stands; with none, the request cannot be made.
      if (it == 0) return measured_body.status();
      break;
    }
    const BodyMeasurements& m = *measured_body;
    const Eigen::VectorXd measured = ControlValues(m);
    // The worst given control's error in units of its tolerance.
    double worst = 0;
    for (int c = 0; c < nc; ++c) {
      if (!out.given[c]) continue;
      const double tol = c == kWeight ? request.weight_tolerance : request.length_tolerance;
      worst = std::max(worst, std::abs(measured[c] - out.requested[c]) / tol);
    }
    if (worst < best) {
      best = worst;
      out.shape = shape;
      out.measured = measured;
      out.measurements = m;
    }
    out.iterations = it + 1;
    if (worst <= 1) break;
    for (int c = 0; c < nc; ++c) {
      if (out.given[c])
        z_in[c] = std::clamp(z_in[c] + (z_req[c] - (measured[c] - maps.mean[c]) / maps.stddev[c]),
                             -6.0, 6.0);
    }
  }
  return out;
}

absl::StatusOr<ShapeConstraint> KnownMeasurementConstraint(
    const ShapeControlMaps& maps, const std::map<std::string, double>& known, int num_betas) {
  if (maps.empty())
    return absl::FailedPreconditionError(
        "known measurements: the model has no shape controls (learn them with `scape learn`)");
  const int k = static_cast<int>(maps.measure_map.cols()) - 1;
  if (num_betas < 1 || num_betas > k)
    return Invalid(absl::StrCat("num_betas ", num_betas, " not in [1, ", k, "]"));
  Eigen::VectorXd z;
  std::vector<bool> given;
  SCAPE_RETURN_IF_ERROR(StandardizeRequest(maps, known, &z, &given));
  std::vector<int> g;
  for (size_t c = 0; c < given.size(); ++c)
    if (given[c]) g.push_back(static_cast<int>(c));
  if (g.empty()) return ShapeConstraint{};
  // Rows scaled by each control's spread, so that every known value weighs alike.
  Eigen::MatrixXd a(g.size(), num_betas);
  Eigen::VectorXd r(g.size());
  for (size_t i = 0; i < g.size(); ++i) {
    const double s = maps.stddev[g[i]];
    a.row(i) = maps.measure_map.row(g[i]).segment(1, num_betas) / s;
    r[i] = (maps.mean[g[i]] + s * z[g[i]] - maps.measure_map(g[i], 0)) / s;
  }
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(a);
  const Eigen::MatrixXd pinv = cod.pseudoInverse();
  ShapeConstraint out;
  out.projector = Eigen::MatrixXd::Identity(num_betas, num_betas) - pinv * a;
  out.offset = pinv * r;
  return out;
}

double PartShapeChange(const TriMesh& a, const Vertices& b, const std::vector<int>& face_part,
                       int part) {
  std::vector<bool> in(a.NumVertices(), false);
  for (int f = 0; f < a.NumFaces(); ++f)
    if (face_part[f] == part)
      for (int c = 0; c < 3; ++c) in[a.faces(f, c)] = true;
  std::vector<int> vs;
  for (int v = 0; v < a.NumVertices(); ++v)
    if (in[v]) vs.push_back(v);
  if (vs.empty()) return 0;
  Vertices pa(vs.size(), 3), pb(vs.size(), 3);
  for (size_t i = 0; i < vs.size(); ++i) {
    pa.row(i) = a.vertices.row(vs[i]);
    pb.row(i) = b.row(vs[i]);
  }
  return (AlignedOnto(pb, pa) - pa).rowwise().norm().mean();
}

}  // namespace scape
