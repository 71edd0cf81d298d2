// Fuzz target: a FitRequest as the daemon receives it (binary protobuf), through the conversions
// and checks every request goes through: the rig (RigFromProto), the fit options
// (FitOptionsFromProto), the starting body (BodyParamsFromProto, against a tube model) and each
// frame (DecodeFrame: PNG views against the rig).
#include <cstdint>

#include "core/databases/tube_model.h"
#include "proto/service_convert.h"
#include "scape/v1/fitting_service.pb.h"
#include "server/request_validation.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const scape::ScapeModel* model = [] {
    scape::TubeModelOptions o;
    o.rings = 8;
    o.segments = 6;
    o.parts = 3;
    o.betas = 3;
    return new scape::ScapeModel(scape::MakeTubeModel(o).value());
  }();
  scape::v1::FitRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  (void)scape::FitOptionsFromProto(request.options(), scape::SequenceFitOptions(), 4,
                                   model->NumBetas(), "options");
  (void)scape::BodyParamsFromProto(request.start(), *model, "start");
  absl::StatusOr<scape::CameraRig> rig = scape::RigFromProto(request.rig(), "rig", 8, 256);
  if (!rig.ok()) return 0;
  for (int i = 0; i < request.frames_size() && i < 4; ++i)
    (void)scape::server::DecodeFrame(request.frames(i), *rig, "frames", 1 << 16);
  return 0;
}
