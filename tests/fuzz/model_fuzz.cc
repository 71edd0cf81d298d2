// Fuzz target: a model file (LoadModel: the protobuf, then the model's validation). A model it
// accepts must synthesize its rest body.
#include <cstdint>
#include <cstdlib>

#include "core/body/synthesizer.h"
#include "proto/model_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = scape::fuzz::WriteScratch(
      "model.scape", std::string_view(reinterpret_cast<const char*>(data), size));
  absl::StatusOr<scape::ScapeModel> model = scape::LoadModel(path);
  if (!model.ok()) return 0;
  auto shared = std::make_shared<const scape::ScapeModel>(std::move(*model));
  auto synth = scape::Synthesizer::Create(shared);
  if (!synth.ok()) return 0;
  scape::BodyParams rest;
  rest.body_pose = Eigen::VectorXd::Zero(shared->skeleton.NumPoseDofs());
  scape::BodyMesh body;
  if (!(*synth)->Synthesize(rest, &body).ok()) std::abort();  // validated: must synthesize
  return 0;
}
