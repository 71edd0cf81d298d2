#include "core/measure/sequence_shape.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/analysis/local_coordinates.h"
#include "core/analysis/shape_analysis.h"
#include "core/geometry/mesh_ops.h"

namespace scape {

absl::Status SequenceShapeOptions::Validate() const {
  if (max_frames < 1)
    return absl::InvalidArgumentError("SequenceShapeOptions.max_frames must be >= 1");
  return reconstruct.Validate();
}

absl::StatusOr<SequenceShape> PostureInvariantSequenceShape(const Synthesizer& synthesizer,
                                                            const std::vector<BodyParams>& frames,
                                                            const SequenceShapeOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (frames.empty()) return absl::InvalidArgumentError("posture-invariant shape: no frames");
  const ScapeModel& model = synthesizer.model();
  const int used = std::min<int>(options.max_frames, static_cast<int>(frames.size()));
  std::vector<Vertices> meshes;
  for (int k = 0; k < used; ++k) {
    const size_t f = used == 1 ? frames.size() - 1 : k * (frames.size() - 1) / (used - 1);
    BodyMesh body;
    if (absl::Status s = synthesizer.Synthesize(frames[f], &body); !s.ok())
      return absl::Status(s.code(), absl::StrCat("frame ", f, ": ", s.message()));
    meshes.push_back(std::move(body.vertices));
  }
  absl::StatusOr<LaplaceTopology> topology =
      LaplaceTopology::Create(model.template_mesh.faces, model.NumVertices());
  if (!topology.ok()) return topology.status();
  const bool human = FindMeasurementJoints(model.skeleton).ok();
  const Eigen::VectorXd& betas = frames.back().betas;
  BodyParams standard;
  standard.body_pose = Eigen::VectorXd::Zero(model.skeleton.NumPoseDofs());
  if (human) {
    absl::StatusOr<BodyParams> t_pose = CanonicalPose(synthesizer, betas);
    if (!t_pose.ok()) return t_pose.status();
    standard = *t_pose;
  }
  standard.betas = betas;
  BodyMesh start;
  if (absl::Status s = synthesizer.Synthesize(standard, &start); !s.ok()) return s;
  absl::StatusOr<SubjectShape> shape = PostureInvariantShape(
      *topology, meshes, start.vertices, /*each=*/true, /*rescale=*/false, options.reconstruct);
  if (!shape.ok()) return shape.status();

  // Each shape stands where the start stood, its joints regressed, and is measured.
  const auto measure = [&](const Vertices& v, SequenceShape* into) -> absl::Status {
    const Vertices placed = AlignedOnto(v, start.vertices);
    const JointPositions joints = model.joint_regressor * placed;
    into->vertices = placed;
    into->joints = joints;
    into->measured = human;
    if (!human) return absl::OkStatus();
    absl::StatusOr<BodyMeasurements> m =
        MeasureMesh({placed, model.template_mesh.faces}, model.face_part, model.skeleton, joints);
    if (!m.ok()) return m.status();
    into->measurements = *m;
    return absl::OkStatus();
  };
  SequenceShape out;
  out.frames = used;
  if (absl::Status s = measure(shape->vertices, &out); !s.ok()) return s;
  std::vector<std::vector<std::pair<std::string, double>>> each;
  std::vector<double> variation;
  for (const Vertices& v : shape->each) {
    SequenceShape one;
    if (absl::Status s = measure(v, &one); !s.ok()) return s;
    each.push_back(MeasurementList(one.measurements));
    variation.push_back(
        1000 * (AlignedOnto(one.vertices, out.vertices) - out.vertices).rowwise().norm().mean());
  }
  // Standard deviations of each measurement over the frames, by name.
  const std::vector<std::pair<std::string, double>> names = MeasurementList(out.measurements);
  std::map<std::string, double> sd;
  for (size_t q = 0; q < names.size(); ++q) {
    double mean = 0, sq = 0;
    for (const auto& e : each) mean += e[q].second / each.size();
    for (const auto& e : each) sq += (e[q].second - mean) * (e[q].second - mean);
    sd[names[q].first] = each.size() > 1 ? std::sqrt(sq / (each.size() - 1)) : 0.0;
  }
  BodyMeasurements& s = out.spread;
  s.height = sd.at("height");
  s.arm_span = sd.at("arm_span");
  s.leg_length = sd.at("leg_length");
  s.chest_girth = sd.at("chest_girth");
  s.waist_girth = sd.at("waist_girth");
  s.hip_girth = sd.at("hip_girth");
  s.volume = sd.at("volume");
  s.arm_length = sd.at("arm_length");
  s.shoulder_width = sd.at("shoulder_width");
  double mean = 0, sq = 0;
  for (const double x : variation) mean += x / variation.size();
  for (const double x : variation) sq += (x - mean) * (x - mean);
  out.variation_mm = mean;
  out.variation_sd_mm = variation.size() > 1 ? std::sqrt(sq / (variation.size() - 1)) : 0.0;
  return out;
}

}  // namespace scape
