#pragma once

// The flow of one StreamFit call, apart from gRPC: which frames it takes, in which order their
// results go out, how far it reads ahead, and when and how it ends.

#include <cstdint>
#include <deque>
#include <optional>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "scape/v1/fitting_service.pb.h"

namespace scape::server {

// The state machine of a stream. A frame read is *pending* from its read until its result is
// queued or it is dropped; at most `queue_frames` frames pend, and until one of them is answered
// the stream issues no read, so HTTP/2 flow control holds the client back. Results go out in the
// order their fits end (a session's frames are fitted in order), one write at a time. The stream
// ends once nothing pends, nothing is being written and every read or write it decided has been
// issued:
//   - OK after the client's last frame, every accepted frame answered;
//   - the first error (a bad frame, a frame not after the previous one), after the results of the
//     frames accepted before it; later frames are not taken;
//   - UNAVAILABLE after a drain (shutdown) while the client was still sending, naming the frames
//     accepted, all of them answered;
//   - CANCELLED after a cancellation (or a failed write), without further results.
// Not thread-safe: the reactor calls it under its mutex, and issues what Next decides after
// letting go of it.
class StreamFitFlow {
 public:
  // What the reactor must do next: start a read, start a write of write_message(), or finish the
  // call with `finish` (decided once).
  struct Actions {
    bool read = false;
    bool write = false;
    std::optional<grpc::Status> finish;
  };

  // `queue_frames` (>= 1): frames that may pend at once (ServerConfig::stream_queue_frames).
  explicit StreamFitFlow(int queue_frames) : queue_frames_(queue_frames) {}

  // Decides the next operations; a read or write decided counts as starting until Issued.
  Actions Next();
  // The read and write of `a` have been started.
  void Issued(const Actions& a);
  // The call was finished by the reactor itself (it was not admitted): Next decides nothing more.
  void EndNow() { finished_ = true; }

  // A read completed (`ok` false: the client sent its last frame). Returns the number of the frame
  // in the stream (0, 1, …) when it is taken: it then pends until Accept, Drop, Fail or FitDone.
  std::optional<int64_t> ReadDone(bool ok);
  // The write of write_message() completed.
  void WriteDone() { writing_ = false; }
  // The call was cancelled (or a write failed): frames are no longer taken nor answered.
  void Cancel() { cancelled_ = true; }
  // Shutdown: no more reads. Returns true when the drain is new: the caller's reaction to it then
  // pends until Drop (so the stream cannot end before it).
  bool Drain();

  // A pending frame or reaction ends without a result.
  void Drop() { --pending_; }
  // A pending frame ends with `error`, which ends the stream (the first error is kept).
  void Fail(const grpc::Status& error);
  // A pending frame was checked and decoded (`checked` the outcome; `index` its frame index,
  // `field` its path in the request, "frames[k]"). It is accepted when the check passed, its index
  // is after the last accepted one and the stream has not stopped: returns true, and it pends
  // until FitDone. Otherwise it ends, and a failed check (or an index not after the last one,
  // InvalidArgument) ends the stream.
  bool Accept(absl::Status checked, int64_t index, const std::string& field);
  // An accepted frame's fit ended: its result is queued for writing unless the stream was
  // cancelled.
  void FitDone(v1::FrameResult result);

  // The index frames must come after: the session's last frame when the stream attaches to it.
  void set_last_index(int64_t index) { last_index_ = index; }
  // True once the stream takes no more frames: cancelled or failed.
  bool stopped() const { return cancelled_ || error_.has_value(); }
  bool cancelled() const { return cancelled_; }
  // The message Next decided to write; stable until WriteDone.
  v1::StreamFitResponse* write_message() { return &write_message_; }
  // Frames accepted, results queued.
  int64_t accepted() const { return accepted_; }
  int64_t results() const { return results_; }
  int pending() const { return pending_; }

 private:
  grpc::Status NotAccepted() const;

  const int queue_frames_;
  v1::StreamFitResponse write_message_;
  std::deque<v1::StreamFitResponse> outbox_;  // results not yet written
  bool reading_ = false, read_closed_ = false, writing_ = false, finished_ = false;
  bool draining_ = false, cancelled_ = false, rejected_ = false;
  int starting_ = 0;  // reads and writes decided but not yet issued: Finish never overtakes them
  int pending_ = 0;
  int64_t received_ = 0, accepted_ = 0, results_ = 0;
  int64_t last_index_ = -1;
  std::optional<grpc::Status> error_;
};

}  // namespace scape::server
