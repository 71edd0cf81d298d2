#include "core/capture/accuracy.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <nlohmann/json.hpp>

#include "core/body/rotation.h"

namespace scape {

FrameAccuracy CompareFrame(const FrameFitResult& fit, const TriMesh* fitted,
                           const FrameGroundTruth& truth, const Vertices* truth_vertices) {
  FrameAccuracy a;
  a.frame = fit.frame;
  a.precision = fit.precision;
  a.recall = fit.recall;
  double sum = 0;
  for (const auto& [name, p] : truth.joints) {
    for (const auto& [fit_name, q] : fit.joints) {
      if (fit_name != name) continue;
      const double e = (p - q).norm();
      sum += e;
      ++a.joints_compared;
      a.joint_error_mm.emplace_back(name, 1000.0 * e);
      break;
    }
  }
  if (a.joints_compared > 0) a.mpjpe_mm = 1000.0 * sum / a.joints_compared;
  if (fitted != nullptr && truth_vertices != nullptr &&
      truth_vertices->rows() == fitted->vertices.rows() && truth_vertices->rows() > 0)
    a.vertex_error_mm = 1000.0 * (fitted->vertices - *truth_vertices).rowwise().norm().mean();
  if (truth.height_m) {
    for (const auto& [name, v] : fit.measurements)
      if (name == "height") a.height_error_mm = 1000.0 * std::abs(v - *truth.height_m);
  }
  if (truth.params) {
    const auto forward = [](const Eigen::Vector3d& orient) {
      const Eigen::Vector3d f = AxisAngleToMatrix(orient) * Eigen::Vector3d::UnitY();
      return Eigen::Vector2d(f.x(), f.y());
    };
    const Eigen::Vector2d a2 = forward(fit.params.global_orient);
    const Eigen::Vector2d b2 = forward(truth.params->global_orient);
    if (a2.norm() > 1e-6 && b2.norm() > 1e-6) {
      const double turn = std::atan2(a2.x() * b2.y() - a2.y() * b2.x(), a2.dot(b2));
      a.heading_error_deg = std::abs(turn) * 180.0 / std::numbers::pi;
    }
  }
  return a;
}

SequenceAccuracy Summarize(const std::vector<FrameAccuracy>& frames) {
  SequenceAccuracy s;
  s.frames = static_cast<int>(frames.size());
  double mpjpe = 0, vertex = 0, height = 0, heading = 0;
  int n_mpjpe = 0, n_vertex = 0, n_height = 0, n_heading = 0;
  std::vector<int> n_joint;  // frames per entry of s.joint_error_mm
  for (const FrameAccuracy& f : frames) {
    for (const auto& [name, e] : f.joint_error_mm) {
      size_t i = 0;
      while (i < s.joint_error_mm.size() && s.joint_error_mm[i].first != name) ++i;
      if (i == s.joint_error_mm.size()) {
        s.joint_error_mm.emplace_back(name, 0.0);
        n_joint.push_back(0);
      }
      s.joint_error_mm[i].second += e;
      ++n_joint[i];
    }
    s.precision += f.precision / std::max<size_t>(1, frames.size());
    s.recall += f.recall / std::max<size_t>(1, frames.size());
    if (f.mpjpe_mm) {
      mpjpe += *f.mpjpe_mm;
      ++n_mpjpe;
    }
    if (f.vertex_error_mm) {
      vertex += *f.vertex_error_mm;
      ++n_vertex;
    }
    if (f.height_error_mm) {
      height += *f.height_error_mm;
      ++n_height;
    }
    if (f.heading_error_deg) {
      heading += *f.heading_error_deg;
      ++n_heading;
      s.flips += *f.heading_error_deg > 90.0;
    }
  }
  if (n_heading > 0) s.heading_error_deg = heading / n_heading;
  if (n_mpjpe > 0) s.mpjpe_mm = mpjpe / n_mpjpe;
  if (n_vertex > 0) s.vertex_error_mm = vertex / n_vertex;
  if (n_height > 0) s.height_error_mm = height / n_height;
  for (size_t i = 0; i < n_joint.size(); ++i) s.joint_error_mm[i].second /= n_joint[i];
  return s;
}

namespace {

// The errors of a frame or a sequence (both have these fields) into `j`.
template <typename Accuracy>
void AddErrors(const Accuracy& a, nlohmann::json* j) {
  if (a.mpjpe_mm) (*j)["mpjpe_mm"] = *a.mpjpe_mm;
  if (a.vertex_error_mm) (*j)["vertex_error_mm"] = *a.vertex_error_mm;
  if (a.height_error_mm) (*j)["height_error_mm"] = *a.height_error_mm;
  if (a.heading_error_deg) (*j)["heading_error_deg"] = *a.heading_error_deg;
  if (!a.joint_error_mm.empty()) {
    nlohmann::json joints = nlohmann::json::object();
    for (const auto& [name, e] : a.joint_error_mm) joints[name] = e;
    (*j)["joint_error_mm"] = std::move(joints);
  }
}

}  // namespace

nlohmann::json AccuracyToJson(const SequenceAccuracy& s) {
  nlohmann::json j = {{"frames", s.frames}, {"precision", s.precision}, {"recall", s.recall}};
  AddErrors(s, &j);
  if (s.heading_error_deg) j["flips"] = s.flips;
  return j;
}

nlohmann::json FrameAccuracyToJson(const FrameAccuracy& f) {
  nlohmann::json j = {{"frame", f.frame}, {"precision", f.precision}, {"recall", f.recall}};
  AddErrors(f, &j);
  return j;
}

}  // namespace scape
