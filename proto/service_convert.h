#pragma once

// Conversions between the fitting service's messages (scape/v1/fitting_service.proto) and core
// types, shared by the daemon and the client. Readers check every field (sizes, ranges, finite
// numbers) and return InvalidArgument naming it by its path in the request, prefixed with `field`
// (e.g. "rig.cameras[2].K: ..."); writers assume valid core values.

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/scape_model.h"
#include "core/camera/camera.h"
#include "core/fit/sequence_fitter.h"
#include "core/measure/sequence_shape.h"
#include "scape/v1/fitting_service.pb.h"

namespace scape {

// Bounds of FitOptions fields (the proto's documented ranges).
inline constexpr int kMinParticles = 4;
inline constexpr int kMaxParticles = 10000;
inline constexpr int kMaxLayers = 200;
inline constexpr double kMaxFrameTimeBudgetS = 3600;
inline constexpr int kMaxShapeFrames = 10000;
inline constexpr int kMaxRefineSweeps = 20;
inline constexpr int kMaxOutlineIterations = 200;
inline constexpr int kMaxLabelChars = 128;
inline constexpr int kMaxCameraNameChars = 64;

// The rig of a request. Checks the camera count (1..max_cameras), names (unique, 1..64 characters
// of [A-Za-z0-9_.-]), sizes (1..max_image_side), value counts, finite numbers, then
// CameraRig::Validate (proper rotations, principal point inside the image). `up` is normalized.
absl::StatusOr<CameraRig> RigFromProto(const v1::Rig& rig, const std::string& field,
                                       int max_cameras, int max_image_side);
void RigToProto(const CameraRig& rig, v1::Rig* out);

// A body of a request for `model`: betas at most the model's components, body_pose empty or
// #DOF values, global_orient and transl empty or 3 values, all finite. Empty fields become 0
// (betas: an empty vector).
absl::StatusOr<BodyParams> BodyParamsFromProto(const v1::BodyParams& body, const ScapeModel& model,
                                               const std::string& field);
void BodyParamsToProto(const BodyParams& params, v1::BodyParams* out);

// True when `body` has any value set (an optional start body).
bool HasBody(const v1::BodyParams& body);

// The sequence fit options of a request: `defaults` with the request's set fields applied, each
// checked against the proto's ranges (threads 1..max_threads, betas 0..the model's components),
// then SequenceFitOptions::Validate.
absl::StatusOr<SequenceFitOptions> FitOptionsFromProto(const v1::FitOptions& options,
                                                       const SequenceFitOptions& defaults,
                                                       int max_threads, int num_betas,
                                                       const std::string& field);
// The options in force as a message (every field set); return_* are left as they are in `out`.
void FitOptionsToProto(const SequenceFitOptions& options, v1::FitOptions* out);

// A sequence's posture-invariant shape as a message (measurements and spread only when measured;
// `seconds` is left as it is in `out`).
void SequenceShapeToProto(const SequenceShape& shape, v1::SequenceShape* out);

// One frame's fit as a result message (without vertices and silhouettes).
void FrameFitToProto(const FrameFitResult& fit, v1::FrameResult* out);
// A result message back into a FrameFitResult (for FrameFitToJson on the client): checks the
// sizes of the body's fields.
absl::StatusOr<FrameFitResult> FrameFitFromProto(const v1::FrameResult& result);

// The model's skeleton, DOFs, shape size and (optionally) template mesh.
void ModelInfoToProto(const ScapeModel& model, bool include_template, v1::ModelInfo* out);
// The skeleton a ModelInfo describes (joints, rest frames, DOFs with limits), for BVH files.
absl::StatusOr<Skeleton> SkeletonFromProto(const v1::ModelInfo& info);

}  // namespace scape
