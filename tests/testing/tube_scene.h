#pragma once

// A synthetic capture with a known answer for fitting tests: a tube model seen by four ring
// cameras at 160×120, and the silhouettes of a chosen body rendered by the CPU rasterizer.

#include <functional>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "core/databases/tube_model.h"
#include "core/camera/rig_io.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/fit/hypothesis_evaluator.h"

namespace scape::testing {

struct TubeScene {
  std::shared_ptr<const ScapeModel> model;
  CameraRig rig;
  std::shared_ptr<SilhouetteRenderer> renderer;
  std::unique_ptr<HypothesisEvaluator> evaluator;  // observations not set yet
  BodyParams truth;
  std::vector<cv::Mat> masks;  // the truth's silhouettes, one per camera
};

// The fitting tests' usual truth: off the origin, both joints bent, a shape off the mean (3 betas).
inline BodyParams BentTubeTruth(const ScapeModel& m) {
  BodyParams p;
  p.transl = Eigen::Vector3d(0.08, -0.05, 0.02);
  p.body_pose = Eigen::VectorXd::Zero(m.skeleton.NumPoseDofs());
  p.body_pose[0] = 0.35;
  p.body_pose[4] = -0.25;
  p.betas = Eigen::Vector3d(0.8, -0.5, 0.0);
  return p;
}

// `make_truth` builds the observed body from the model (for its DOF count).
inline void MakeTubeScene(int rings, int segments, int parts, int betas, int low_detail_faces,
                          const std::function<BodyParams(const ScapeModel&)>& make_truth,
                          TubeScene* scene) {
  TubeModelOptions o;
  o.rings = rings;
  o.segments = segments;
  o.parts = parts;
  o.betas = betas;
  scene->model = std::make_shared<const ScapeModel>(MakeTubeModel(o).value());
  scene->rig = MakeRingRig(4, 3.0, 1.0, Eigen::Vector3d(0, 0, 0.5), 160, 120, 50.0);
  scene->renderer = std::shared_ptr<SilhouetteRenderer>(CpuRasterizer::Create().value());
  HypothesisEvaluatorOptions eo;
  eo.low_detail_faces = low_detail_faces;
  scene->evaluator =
      HypothesisEvaluator::Create(scene->model, scene->rig, scene->renderer, eo).value();
  scene->truth = make_truth(*scene->model);
  BodyMesh body;
  ASSERT_TRUE(Synthesizer::Create(scene->model).value()->Synthesize(scene->truth, &body).ok());
  ASSERT_TRUE(scene->renderer
                  ->Render(body.vertices, scene->model->template_mesh.faces, scene->rig.cameras,
                           &scene->masks)
                  .ok());
}

}  // namespace scape::testing
