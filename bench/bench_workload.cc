#include "bench/bench_workload.h"

#include <cmath>

#include <opencv2/imgcodecs.hpp>

#include "core/body/synthesizer.h"
#include "core/camera/rig_transforms.h"
#include "core/capture/capture.h"
#include "core/databases/tube_model.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/synth/motion.h"
#include "proto/model_io.h"

namespace scape::bench {

absl::StatusOr<std::shared_ptr<const ScapeModel>> LoadBenchModel(const std::string& path) {
  if (path.empty()) {
    TubeModelOptions o;
    o.rings = 60;
    o.segments = 40;
    o.parts = 3;
    o.betas = 3;
    auto tube = MakeTubeModel(o);
    if (!tube.ok()) return tube.status();
    return std::make_shared<const ScapeModel>(std::move(*tube));
  }
  auto m = LoadModel(path);
  if (!m.ok()) return m.status();
  return std::make_shared<const ScapeModel>(std::move(*m));
}

Workload MakeWorkload(std::shared_ptr<const ScapeModel> model, int frames, int width, int height,
                      bool tube) {
  Workload w;
  w.model = model;
  w.rig = tube ? MakeRingRig(4, 3.0, 1.0, Eigen::Vector3d(0, 0, 0.5), width, height, 50.0)
               : MakeRingRig(4, 3.0, 1.5, Eigen::Vector3d(0, 0, 0.9), width, height, 60.0);
  auto synth = Synthesizer::Create(model).value();
  CpuRasterizer renderer{CpuRasterizerOptions()};
  BodyParams rest;
  rest.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
  BodyMesh body;
  synth->Synthesize(rest, &body).IgnoreError();
  const Eigen::Vector3d offset = StandingOffset(body.vertices, CaptureVolumeCentre(w.rig));
  for (int i = 0; i < frames; ++i) {
    BodyParams p = rest;
    // 1 cm per frame, back and forth over 60 cm.
    const int phase = i % 120;
    p.transl = offset + Eigen::Vector3d(0.01 * (phase < 60 ? phase : 120 - phase), 0, 0);
    for (int d = 0; d < p.body_pose.size(); ++d) p.body_pose[d] = 0.15 * std::sin(0.3 * i + d);
    model->skeleton.ClampToLimits(&p.body_pose);
    synth->Synthesize(p, &body).IgnoreError();
    std::vector<cv::Mat> masks;
    renderer.Render(body.vertices, model->template_mesh.faces, w.rig.cameras, &masks).IgnoreError();
    v1::Frame f;
    f.set_index(i);
    f.set_timestamp_s(i / 30.0);
    for (int c = 0; c < w.rig.NumCameras(); ++c) {
      std::vector<uchar> png;
      cv::imencode(".png", masks[c], png);
      (*f.mutable_views())[w.rig.cameras[c].name] = std::string(png.begin(), png.end());
    }
    w.masks.push_back(std::move(masks));
    w.frames.push_back(std::move(f));
  }
  return w;
}

}  // namespace scape::bench
