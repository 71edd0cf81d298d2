#pragma once

// What a fit takes from a request (a session, a Fit call or a job): the rig, the fit options, the
// result fields and the starting body; the frames; and the call's deadline as a time budget.
// Errors are InvalidArgument naming the field by its path in the request.

#include <optional>
#include <vector>

#include <google/protobuf/repeated_ptr_field.h>
#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/fit/sequence_fitter.h"
#include "scape/v1/fitting_service.pb.h"
#include "server/daemon_state.h"
#include "server/request_validation.h"
#include "server/session.h"

namespace scape::server {

// The rig, options and starting body of a session, a Fit call or a job.
struct FitSetup {
  CameraRig rig;
  // The request's options over the daemon's defaults.
  SequenceFitOptions options;
  ResultFields fields;
  // The first frame's starting body, when the request gives one.
  std::optional<BodyParams> start;
  // A session carrying on a sequence fitted elsewhere (CreateSessionRequest.resume).
  std::optional<SequenceProgress> progress;
};

// Checks and converts a request's rig (`has_rig` false: "rig: missing"), options and starting body
// against the daemon's limits and model.
absl::StatusOr<FitSetup> ParseFitSetup(const DaemonState* state, bool has_rig, const v1::Rig& rig,
                                       const v1::FitOptions& options, const v1::BodyParams& start);

// Checks and converts CreateSessionRequest.resume into `setup` (which must have a start).
absl::Status ParseResume(const DaemonState* state, const v1::SequenceState& resume,
                         FitSetup* setup);

// Checks the frame count of a Fit call or job: 1..max_frames_per_request.
absl::Status CheckFrameCount(const DaemonState* state, int n);

// Decodes every frame of a Fit call or job against `rig`; their indices must increase strictly.
absl::StatusOr<std::vector<DecodedFrame>> DecodeFrames(
    const DaemonState* state, const google::protobuf::RepeatedPtrField<v1::Frame>& frames,
    const CameraRig& rig);

// Seconds left before the call's deadline, at least a millisecond; 0 when it has none or more than
// 10^6 s are left (the FitControl::time_budget_s of the call's fits).
double DeadlineBudget(const grpc::CallbackServerContext* context);

}  // namespace scape::server
