#pragma once

// The thin client library of scaped (scape/v1/fitting_service.proto): channels to one or more
// daemons picked round robin per unit of work (a Fit call, a job, a whole stream with its session,
// which live on one daemon; a DNS name stands for every address it resolves to, e.g. a Kubernetes
// headless Service's pods), TLS and bearer-token credentials, deadlines, and retries where they
// are safe:
//   - calls that only read (GetModelInfo, GetJob, ListJobs, GetMetrics) and Fit (a pure function
//     of its request) are retried on UNAVAILABLE and RESOURCE_EXHAUSTED on the next daemon;
//   - calls that create something (CreateSession, SubmitJob) only when the daemon did not take the
//     call: it could not be reached, was shutting down, or was at capacity;
//   - a stream cut by a daemon that shut down or died (UNAVAILABLE) resumes on the next daemon: a
//     new session carries on the sequence from what its results established (the last body, the
//     one before it, the frames fitted: CreateSessionRequest.resume), and every frame without a
//     result is sent again, in order; each frame is answered exactly once.
// Errors are absl::Status with the gRPC code and the daemon's message prefixed by its address.

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "scape/v1/fitting_service.grpc.pb.h"

namespace scape::client {

struct ClientOptions {
  // host:port of each daemon, at least one.
  std::vector<std::string> servers;
  // Bearer token sent as `authorization: Bearer <token>` ("" = none).
  std::string token;
  // TLS: on with `tls`, or when any of the files is given. CA of the daemon's certificate (PEM;
  // "" = the system's roots); client certificate chain and key for mutual TLS (both or neither);
  // the name to check the certificate against instead of the host ("" = the host).
  bool tls = false;
  std::string tls_ca_file, tls_cert_file, tls_key_file, tls_server_name;
  // Deadline of each unary call and of waiting for a job, seconds (0 = none); streams have none.
  double timeout_s = 0;
  // Further tries of a safe call (see the file comment), each on the next daemon, >= 0.
  int retries = 2;
  // First pause between tries, seconds, doubled per try.
  double retry_backoff_s = 0.2;
  // Largest message sent or received, bytes.
  int64_t max_message_bytes = 64 << 20;

  absl::Status Validate() const;
};

// What a stream did.
struct StreamStats {
  int64_t frames = 0;                // frames of the sequence
  int64_t results = 0;               // results delivered
  int resumes = 0;                   // times it moved to another daemon
  std::vector<std::string> servers;  // the daemons it used, in order
  // The posture-invariant shape asked for (StreamSequence's shape_frames > 0) from the last
  // session's frames (the whole sequence unless it resumed elsewhere); why not, when it is absent.
  std::optional<v1::SequenceShape> shape;
  std::string shape_error;
};

// Every address the daemons of `servers` ("host:port", "[v6]:port") stand for: an IP address as
// it is, a DNS name as each address it resolves to (in resolver order, duplicates dropped). With
// TLS the certificate is still checked against the name (ClientOptions.tls_server_name, or the
// name itself). InvalidArgument naming the entry that is not host:port or does not resolve.
struct ResolvedServer {
  std::string address;  // what the channel connects to ("10.0.0.7:50051")
  std::string name;     // what the user gave ("scaped.studio.svc:50051")
};
absl::StatusOr<std::vector<ResolvedServer>> ResolveServers(const std::vector<std::string>& servers);

// A long take split over several daemons (ScapeClient::FitTake).
struct TakeOptions {
  // Chunks fitted at once, each a stream on the next daemon, >= 1 (1: one stream).
  int chunks = 1;
  // Frames a chunk fits before its own first one, >= 0: the end of the chunk before it, fitted
  // again so that its track has settled where its own frames begin (and the two can be compared).
  int overlap = 8;
  // Frames whose fits make the take's shape before the other chunks start (the first chunk's
  // first ones), >= 1; 0 = the daemon's default shape frames.
  int shape_frames = 0;
  // Fit this chunk alone, in [0, chunks) (−1: every chunk): one pod of a Kubernetes Indexed Job
  // each, StitchTake making the take of their results. A chunk after the first makes the take's
  // shape itself from the first chunk's shape frames, as the first chunk does: the search is
  // deterministic for its seed, so every pod holds the same shape.
  int only_chunk = -1;
};

// One chunk's results, as FitTake with TakeOptions::only_chunk gives them.
struct ChunkResults {
  int chunk = 0;                         // its index, in [0, chunks)
  int chunks = 0;                        // of the take
  int64_t first = 0, end = 0;            // its frames [first, end) of the take, overlap included
  std::vector<v1::FrameResult> results;  // one per frame of [first, end), in order
};

// What FitTake did.
struct TakeStats {
  int64_t frames = 0;
  int chunks = 0;
  int resumes = 0;  // times a chunk's stream moved to another daemon
  // Per chunk: its frames [first, end) including the overlap, and the daemons it used.
  std::vector<std::pair<int64_t, int64_t>> ranges;
  std::vector<std::vector<std::string>> servers;
  // Per chunk boundary (chunks − 1 of them): over the overlap frames both chunks fitted, the
  // largest joint-angle difference (radians) and joint distance (metres) between their results.
  std::vector<double> overlap_max_angle_rad, overlap_max_joint_m;
};

// The take made of all its chunks' results (each chunk once, in any order): `on_result` gets one
// result per frame, in take order, from the chunk that owns it (chunk k owns the frames after
// chunk k−1's end), and the stats the overlap agreement (servers and resumes empty).
// InvalidArgument naming the chunk that is missing, repeated, of another take or inconsistent.
absl::StatusOr<TakeStats> StitchTake(std::vector<ChunkResults> chunks,
                                     const std::function<void(const v1::FrameResult&)>& on_result);

// Produces frame i (0-based) of a sequence for StreamSequence (e.g. reading its PNGs from disk).
using FrameSource = std::function<absl::StatusOr<v1::Frame>(int64_t i)>;

class ScapeClient {
 public:
  static absl::StatusOr<std::unique_ptr<ScapeClient>> Create(const ClientOptions& options);

  absl::StatusOr<v1::ModelInfo> GetModelInfo(bool include_template);
  absl::StatusOr<v1::Metrics> GetMetrics(int server_index = 0);
  // grpc.health.v1.Health/Check of daemon `server_index` for `service` ("" = the whole daemon;
  // "scape.v1.ScapeFitter"): true when SERVING, false when it answers otherwise (e.g. NOT_SERVING
  // while it drains); an error when it cannot be asked.
  absl::StatusOr<bool> Health(int server_index, const std::string& service = "");
  // The address (and name) of daemon `server_index`, as errors name it.
  std::string ServerLabel(int server_index) const;
  absl::StatusOr<v1::FitResponse> Fit(const v1::FitRequest& request);

  // Streams frames 0..count−1 through a new session (rig, options, start) with StreamFit and calls
  // `on_result` with each result in frame order; closes the session at the end, asking for the
  // posture-invariant shape of `shape_frames` of its frames when > 0. `on_progress` (may be empty)
  // gets (frames sent, results) as they change.
  absl::StatusOr<StreamStats> StreamSequence(
      const v1::Rig& rig, const v1::FitOptions& options, const v1::BodyParams& start, int64_t count,
      const FrameSource& frames, const std::function<void(const v1::FrameResult&)>& on_result,
      const std::function<void(int64_t, int64_t)>& on_progress = {}, int shape_frames = 0);

  // Fits frames 0..count−1 as one take split over the daemons (TakeOptions): the first chunk
  // from `start`, until its first shape_frames frames have made the take's shape; then every
  // other chunk at once, each on the next daemon, fitted from that shape (held) with its first
  // frame cold, `overlap` frames before its own. Each chunk's stream moves on like
  // StreamSequence's when its daemon dies. `on_result` gets one result per frame, in frame
  // order: each chunk's own frames (the overlap frames from the chunk before). With chunks = 1
  // it is StreamSequence. `frames` is called from the chunks' threads at once. With
  // take.only_chunk = k, only chunk k (its overlap frames included) goes to `on_result`, in
  // order; its frames are stats.ranges[k].
  absl::StatusOr<TakeStats> FitTake(const v1::Rig& rig, const v1::FitOptions& options,
                                    const v1::BodyParams& start, int64_t count,
                                    const FrameSource& frames,
                                    const std::function<void(const v1::FrameResult&)>& on_result,
                                    const TakeOptions& take);

  // Jobs live on the daemon that took them; the calls on a job id ask each daemon in turn.
  absl::StatusOr<v1::Job> SubmitJob(const v1::SubmitJobRequest& request);
  absl::StatusOr<v1::Job> GetJob(const std::string& job_id, bool include_results);
  absl::StatusOr<v1::Job> CancelJob(const std::string& job_id);
  // Calls `on_update` with each update until the job ends; returns the last job state.
  absl::StatusOr<v1::Job> WatchJob(const std::string& job_id, bool include_results,
                                   const std::function<void(const v1::JobUpdate&)>& on_update);
  // The jobs of every daemon, newest first per daemon (a daemon that cannot be reached is an
  // error unless another answers; its address is then in `unreachable`).
  absl::StatusOr<std::vector<v1::Job>> ListJobs(v1::JobState state, int limit,
                                                std::vector<std::string>* unreachable = nullptr);

  // Silhouettes of a body in a rig, through a temporary session; with `measurements` (the model's
  // shape controls by name), its shape made from them (RenderResponse.measured).
  absl::StatusOr<v1::RenderResponse> Render(const v1::Rig& rig, const v1::BodyParams& body,
                                            const std::map<std::string, double>& measurements = {});

  int num_servers() const { return static_cast<int>(servers_.size()); }

 private:
  struct Server {
    std::string address;  // what the channel connects to
    std::string name;     // the ClientOptions.servers entry it came from
    std::shared_ptr<grpc::Channel> channel;
    std::unique_ptr<v1::ScapeFitter::Stub> stub;
  };
  enum class Safety { kIdempotent, kCreates };

  explicit ScapeClient(const ClientOptions& options) : options_(options) {}
  // The next daemon, round robin.
  size_t Next();
  void Prepare(grpc::ClientContext* context, bool deadline) const;
  bool Retryable(const grpc::Status& status, Safety safety) const;
  void Backoff(int attempt) const;
  absl::Status Error(const Server& server, const grpc::Status& status) const;
  // One call of the unary stub method on a server, with a fresh prepared context and the response
  // cleared first (for WithRetries and OnJobServer).
  template <typename Method, typename Request, typename Response>
  auto UnaryCall(Method method, const Request& request, Response* response) {
    return [this, method, &request, response](Server& server) {
      grpc::ClientContext context;
      Prepare(&context, true);
      response->Clear();
      return ((*server.stub).*method)(&context, request, response);
    };
  }
  // Runs call(server) on successive daemons while it fails in a retryable way.
  template <typename Call>
  absl::Status WithRetries(Safety safety, Call&& call, size_t* used = nullptr);
  // StreamSequence carrying on `carry` (may be null: a new sequence).
  absl::StatusOr<StreamStats> StreamFrom(
      const v1::Rig& rig, const v1::FitOptions& options, const v1::BodyParams& start,
      const v1::SequenceState* carry, int64_t count, const FrameSource& frames,
      const std::function<void(const v1::FrameResult&)>& on_result,
      const std::function<void(int64_t, int64_t)>& on_progress, int shape_frames);
  // CreateSession on the next daemon that takes it (retried only where the daemon clearly did
  // not); `index` receives that daemon's index.
  absl::Status CreateSessionOnNext(const v1::CreateSessionRequest& create, v1::Session* session,
                                   size_t* index);
  // Runs call(server) on each daemon (first `first`) until one answers other than NOT_FOUND.
  template <typename Call>
  absl::Status OnJobServer(const std::string& job_id, Call&& call);

  ClientOptions options_;
  std::vector<Server> servers_;
  std::atomic<size_t> next_{0};
};

// Exit code of scape-client for a status (a script can rely on these):
//   0 OK, 1 other failure, 2 bad input (INVALID_ARGUMENT, OUT_OF_RANGE), 3 NOT_FOUND,
//   4 no daemon could do it (UNAVAILABLE, DEADLINE_EXCEEDED), 5 UNAUTHENTICATED or
//   PERMISSION_DENIED, 6 RESOURCE_EXHAUSTED, 7 FAILED_PRECONDITION, 8 CANCELLED (e.g. a job
//   cancelled while watched).
int ExitCode(const absl::Status& status);

}  // namespace scape::client
