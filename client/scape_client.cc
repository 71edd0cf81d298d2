#include "client/scape_client.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <sys/socket.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "client/raw_unary.h"
#include "core/fit/sequence_fitter.h"
#include "core/util/file_io.h"
#include "core/util/host_port.h"

namespace scape::client {
namespace {

// A file a flag names; InvalidArgument naming the flag and the file when it cannot be read.
absl::StatusOr<std::string> ReadFile(const std::string& path, const char* what) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok())
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", bytes.status().message()));
  return bytes;
}

// True when `body` has any value set.
bool AnyBody(const v1::BodyParams& body) {
  return body.betas_size() + body.body_pose_size() + body.global_orient_size() +
             body.transl_size() >
         0;
}

bool IsIpLiteral(const std::string& host) {
  unsigned char buf[sizeof(in6_addr)];
  return inet_pton(AF_INET, host.c_str(), buf) == 1 || inet_pton(AF_INET6, host.c_str(), buf) == 1;
}

}  // namespace

absl::StatusOr<std::vector<ResolvedServer>> ResolveServers(
    const std::vector<std::string>& servers) {
  std::vector<ResolvedServer> out;
  const auto add = [&](std::string address, const std::string& name) {
    for (const ResolvedServer& r : out)
      if (r.address == address) return;
    out.push_back({std::move(address), name});
  };
  for (const std::string& s : servers) {
    std::string host, port;
    if (!SplitHostPort(s, &host, &port))
      return absl::InvalidArgumentError(
          absl::StrCat("--server: \"", s, "\" is not host:port (IPv6: [address]:port)"));
    if (IsIpLiteral(host)) {
      add(s, s);
      continue;
    }
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    const int rc = getaddrinfo(host.c_str(), port.c_str(), &hints, &found);
    if (rc != 0)
      return absl::InvalidArgumentError(
          absl::StrCat("--server: cannot resolve \"", host, "\": ", gai_strerror(rc)));
    for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
      char ip[INET6_ADDRSTRLEN] = {};
      if (a->ai_family == AF_INET)
        inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(a->ai_addr)->sin_addr, ip, sizeof(ip));
      else if (a->ai_family == AF_INET6)
        inet_ntop(AF_INET6, &reinterpret_cast<sockaddr_in6*>(a->ai_addr)->sin6_addr, ip,
                  sizeof(ip));
      else
        continue;
      add(a->ai_family == AF_INET6 ? absl::StrCat("[", ip, "]:", port)
                                   : absl::StrCat(ip, ":", port),
          s);
    }
    freeaddrinfo(found);
  }
  return out;
}

absl::Status ClientOptions::Validate() const {
  if (servers.empty()) return absl::InvalidArgumentError("--server: no daemon address");
  for (const std::string& s : servers) {
    std::string host, port;
    if (!SplitHostPort(s, &host, &port))
      return absl::InvalidArgumentError(
          absl::StrCat("--server: \"", s, "\" is not host:port (IPv6: [address]:port)"));
  }
  if (tls_cert_file.empty() != tls_key_file.empty())
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  if (!(timeout_s >= 0)) return absl::InvalidArgumentError("--timeout: must be >= 0");
  if (retries < 0) return absl::InvalidArgumentError("--retries: must be >= 0");
  if (!(retry_backoff_s >= 0)) return absl::InvalidArgumentError("retry backoff must be >= 0");
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<ScapeClient>> ScapeClient::Create(const ClientOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::unique_ptr<ScapeClient> client(new ScapeClient(options));
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  const bool tls = options.tls || !options.tls_ca_file.empty() || !options.tls_cert_file.empty();
  if (tls) {
    grpc::SslCredentialsOptions ssl;
    if (!options.tls_ca_file.empty()) {
      auto ca = ReadFile(options.tls_ca_file, "--tls-ca");
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = *ca;
    }
    if (!options.tls_cert_file.empty()) {
      auto cert = ReadFile(options.tls_cert_file, "--tls-cert");
      if (!cert.ok()) return cert.status();
      auto key = ReadFile(options.tls_key_file, "--tls-key");
      if (!key.ok()) return key.status();
      ssl.pem_cert_chain = *cert;
      ssl.pem_private_key = *key;
    }
    credentials = grpc::SslCredentials(ssl);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  absl::StatusOr<std::vector<ResolvedServer>> resolved = ResolveServers(options.servers);
  if (!resolved.ok()) return resolved.status();
  for (const ResolvedServer& r : *resolved) {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
    args.SetMaxSendMessageSize(static_cast<int>(options.max_message_bytes));
    // A resolved name's certificate is the name's, not its address's.
    std::string host, port;
    SplitHostPort(r.name, &host, &port);
    if (!options.tls_server_name.empty())
      args.SetSslTargetNameOverride(options.tls_server_name);
    else if (r.name != r.address)
      args.SetSslTargetNameOverride(host);
    Server s;
    s.address = r.address;
    s.name = r.name;
    s.channel = grpc::CreateCustomChannel(r.address, credentials, args);
    s.stub = v1::ScapeFitter::NewStub(s.channel);
    client->servers_.push_back(std::move(s));
  }
  return client;
}

size_t ScapeClient::Next() { return next_.fetch_add(1) % servers_.size(); }

void ScapeClient::Prepare(grpc::ClientContext* context, bool deadline) const {
  if (!options_.token.empty()) context->AddMetadata("authorization", "Bearer " + options_.token);
  if (deadline && options_.timeout_s > 0)
    context->set_deadline(std::chrono::system_clock::now() +
                          std::chrono::duration_cast<std::chrono::system_clock::duration>(
                              std::chrono::duration<double>(options_.timeout_s)));
}

bool ScapeClient::Retryable(const grpc::Status& s, Safety safety) const {
  if (safety == Safety::kIdempotent)
    return s.error_code() == grpc::StatusCode::UNAVAILABLE ||
           s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED;
  if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) return true;
  if (s.error_code() != grpc::StatusCode::UNAVAILABLE) return false;
  // A call that creates something is tried again only when the daemon cannot have taken it.
  return absl::StrContains(s.error_message(), "failed to connect") ||
         absl::StrContains(s.error_message(), "onnection refused") ||
         absl::StrContains(s.error_message(), "shutting down");
}

void ScapeClient::Backoff(int attempt) const {
  const double pause = std::min(2.0, options_.retry_backoff_s * double(1 << std::min(attempt, 10)));
  std::this_thread::sleep_for(std::chrono::duration<double>(pause));
}

absl::Status ScapeClient::Error(const Server& server, const grpc::Status& status) const {
  const std::string who = server.name == server.address
                              ? server.address
                              : absl::StrCat(server.address, " (", server.name, ")");
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                      absl::StrCat(who, ": ", status.error_message()));
}

template <typename Call>
absl::Status ScapeClient::WithRetries(Safety safety, Call&& call, size_t* used) {
  grpc::Status last;
  size_t index = Next();
  for (int attempt = 0;; ++attempt) {
    Server& server = servers_[index];
    last = call(server);
    if (last.ok()) {
      if (used) *used = index;
      return absl::OkStatus();
    }
    if (attempt >= options_.retries || !Retryable(last, safety)) return Error(server, last);
    Backoff(attempt);
    index = Next();
  }
}

template <typename Call>
absl::Status ScapeClient::OnJobServer(const std::string& job_id, Call&& call) {
  absl::Status first_error;
  bool any_answer = false;
  for (Server& server : servers_) {
    grpc::Status s = call(server);
    if (s.ok()) return absl::OkStatus();
    if (s.error_code() == grpc::StatusCode::NOT_FOUND) {
      any_answer = true;
      continue;
    }
    if (s.error_code() == grpc::StatusCode::UNAVAILABLE && servers_.size() > 1) {
      if (first_error.ok()) first_error = Error(server, s);
      continue;
    }
    return Error(server, s);
  }
  if (!first_error.ok() && !any_answer) return first_error;
  if (!first_error.ok())
    return absl::NotFoundError(absl::StrCat("job_id: no daemon that answered has job \"", job_id,
                                            "\" (", first_error.message(), ")"));
  return absl::NotFoundError(absl::StrCat("job_id: no daemon has job \"", job_id, "\""));
}

absl::StatusOr<v1::ModelInfo> ScapeClient::GetModelInfo(bool include_template) {
  v1::GetModelInfoRequest request;
  request.set_include_template(include_template);
  v1::ModelInfo info;
  absl::Status s = WithRetries(Safety::kIdempotent,
                               UnaryCall(&v1::ScapeFitter::Stub::GetModelInfo, request, &info));
  if (!s.ok()) return s;
  return info;
}

absl::StatusOr<v1::Metrics> ScapeClient::GetMetrics(int server_index) {
  if (server_index < 0 || server_index >= num_servers())
    return absl::InvalidArgumentError("server index out of range");
  grpc::ClientContext context;
  Prepare(&context, true);
  v1::Metrics metrics;
  grpc::Status s = servers_[server_index].stub->GetMetrics(&context, {}, &metrics);
  if (!s.ok()) return Error(servers_[server_index], s);
  return metrics;
}

absl::StatusOr<bool> ScapeClient::Health(int server_index, const std::string& service) {
  if (server_index < 0 || server_index >= num_servers())
    return absl::InvalidArgumentError("server index out of range");
  if (service.size() > 127) return absl::InvalidArgumentError("health: service name too long");
  Server& server = servers_[server_index];
  // grpc.health.v1 has no installed stubs: its two messages by hand. HealthCheckRequest is
  // field 1 (string service); HealthCheckResponse field 1 (enum status, SERVING = 1).
  std::string request;
  if (!service.empty()) {
    request.push_back(0x0a);
    request.push_back(static_cast<char>(service.size()));
    request += service;
  }
  grpc::ClientContext context;
  Prepare(&context, true);
  if (options_.timeout_s <= 0)
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  std::string bytes;
  const grpc::Status status =
      RawUnaryCall(server.channel, &context, "/grpc.health.v1.Health/Check", request, &bytes);
  if (!status.ok()) return Error(server, status);
  // Field 1, varint: 0x08 then the value (absent = UNKNOWN, 0).
  int value = 0;
  for (size_t i = 0; i + 1 < bytes.size(); ++i)
    if (bytes[i] == 0x08) {
      value = static_cast<unsigned char>(bytes[i + 1]);
      break;
    }
  return value == 1;
}

std::string ScapeClient::ServerLabel(int server_index) const {
  const Server& s = servers_.at(server_index);
  return s.name == s.address ? s.address : absl::StrCat(s.address, " (", s.name, ")");
}

absl::StatusOr<v1::FitResponse> ScapeClient::Fit(const v1::FitRequest& request) {
  v1::FitResponse response;
  absl::Status s =
      WithRetries(Safety::kIdempotent, UnaryCall(&v1::ScapeFitter::Stub::Fit, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<StreamStats> ScapeClient::StreamSequence(
    const v1::Rig& rig, const v1::FitOptions& options, const v1::BodyParams& start, int64_t count,
    const FrameSource& frames, const std::function<void(const v1::FrameResult&)>& on_result,
    const std::function<void(int64_t, int64_t)>& on_progress, int shape_frames) {
  return StreamFrom(rig, options, start, nullptr, count, frames, on_result, on_progress,
                    shape_frames);
}

absl::StatusOr<StreamStats> ScapeClient::StreamFrom(
    const v1::Rig& rig, const v1::FitOptions& options, const v1::BodyParams& start,
    const v1::SequenceState* carry, int64_t count, const FrameSource& frames,
    const std::function<void(const v1::FrameResult&)>& on_result,
    const std::function<void(int64_t, int64_t)>& on_progress, int shape_frames) {
  StreamStats stats;
  stats.frames = count;
  // What the sequence has established, mirrored from its results as the daemon's fitter holds it
  // (SequenceFitter::SetStart): the last body fitted, the one before it when the last frame was
  // tracked from it, the shape and the frames fitted; a stream moved to another daemon carries on
  // from it. A chunk of a take starts with the take's shape and no body.
  v1::BodyParams last_body = start;
  std::optional<v1::BodyParams> before_last;
  google::protobuf::RepeatedField<double> shape;
  int64_t fitted = 0;
  if (carry != nullptr) {
    shape = carry->shape();
    fitted = carry->frames_fitted();
  }
  int64_t next = 0;  // first frame without a result
  for (int attempt = 0;; ++attempt) {
    // A session on the next daemon.
    v1::CreateSessionRequest create;
    *create.mutable_rig() = rig;
    *create.mutable_options() = options;
    *create.mutable_start() = last_body;
    if (fitted > 0) {
      create.mutable_resume()->set_frames_fitted(fitted);
      if (before_last) *create.mutable_resume()->mutable_before_start() = *before_last;
      *create.mutable_resume()->mutable_shape() = shape;
    }
    create.set_label("scape-client stream");
    v1::Session session;
    size_t index = 0;
    absl::Status s = CreateSessionOnNext(create, &session, &index);
    if (!s.ok()) return s;
    Server& server = servers_[index];
    stats.servers.push_back(server.address);

    grpc::ClientContext context;
    Prepare(&context, false);
    std::unique_ptr<grpc::ClientReaderWriter<v1::StreamFitRequest, v1::StreamFitResponse>> stream =
        server.stub->StreamFit(&context);
    std::mutex mu;
    int64_t sent = next;
    absl::Status source_error;
    const int64_t first = next;
    // The writer: frames as fast as flow control lets them go.
    std::thread writer([&] {
      for (int64_t i = first; i < count; ++i) {
        absl::StatusOr<v1::Frame> frame = frames(i);
        if (!frame.ok()) {
          std::lock_guard<std::mutex> lock(mu);
          source_error = frame.status();
          context.TryCancel();
          return;
        }
        v1::StreamFitRequest request;
        if (i == first) request.set_session_id(session.session_id());
        *request.mutable_frame() = std::move(*frame);
        if (!stream->Write(request)) return;
        {
          std::lock_guard<std::mutex> lock(mu);
          sent = i + 1;
        }
      }
      stream->WritesDone();
    });
    v1::StreamFitResponse response;
    while (stream->Read(&response)) {
      const v1::FrameResult& r = response.result();
      if (!r.has_error()) {
        before_last = r.tracked() && AnyBody(last_body) ? std::optional<v1::BodyParams>(last_body)
                                                        : std::nullopt;
        last_body = r.params();
        shape = r.sequence_shape();
        ++fitted;
      }
      on_result(r);
      ++next;
      ++stats.results;
      if (on_progress) {
        std::lock_guard<std::mutex> lock(mu);
        on_progress(sent, stats.results);
      }
    }
    writer.join();
    grpc::Status status = stream->Finish();
    {
      // Best effort: the daemon closes idle sessions anyway.
      grpc::ClientContext close_context;
      Prepare(&close_context, true);
      v1::CloseSessionRequest close;
      close.set_session_id(session.session_id());
      const bool ask_shape = status.ok() && shape_frames > 0;
      if (ask_shape) close.set_posture_invariant_shape_frames(shape_frames);
      v1::CloseSessionResponse closed;
      const grpc::Status c = server.stub->CloseSession(&close_context, close, &closed);
      if (ask_shape && c.ok() && closed.has_posture_invariant_shape())
        stats.shape = closed.posture_invariant_shape();
      else if (ask_shape)
        stats.shape_error = Error(server, c).ToString();
    }
    if (!source_error.ok()) return source_error;
    if (status.ok()) {
      if (next != count)
        return absl::InternalError(absl::StrCat(server.address, ": the stream ended after ", next,
                                                " of ", count, " results"));
      return stats;
    }
    // A daemon that shut down answered every frame it accepted: the rest go elsewhere.
    const bool resumable =
        (status.error_code() == grpc::StatusCode::UNAVAILABLE && next < count) ||
        (status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED && next == first);
    if (!resumable || attempt >= options_.retries) return Error(server, status);
    ++stats.resumes;
    Backoff(attempt);
  }
}

namespace {

// The largest joint-angle difference (radians) and joint distance (metres) between two results of
// one frame, into `angle` and `joint`.
void Disagreement(const v1::FrameResult& a, const v1::FrameResult& b, double* angle,
                  double* joint) {
  const auto& pa = a.params().body_pose();
  const auto& pb = b.params().body_pose();
  for (int j = 0; j < std::min(pa.size(), pb.size()); ++j)
    *angle = std::max(*angle, std::abs(pa[j] - pb[j]));
  for (int j = 0; j < std::min(a.joints_size(), b.joints_size()); ++j) {
    const v1::NamedPoint &p = a.joints(j), &q = b.joints(j);
    *joint = std::max(
        *joint, std::sqrt((p.x() - q.x()) * (p.x() - q.x()) + (p.y() - q.y()) * (p.y() - q.y()) +
                          (p.z() - q.z()) * (p.z() - q.z())));
  }
}

}  // namespace

absl::StatusOr<TakeStats> StitchTake(std::vector<ChunkResults> chunks,
                                     const std::function<void(const v1::FrameResult&)>& on_result) {
  if (chunks.empty()) return absl::InvalidArgumentError("stitch: no chunks");
  std::sort(chunks.begin(), chunks.end(),
            [](const ChunkResults& a, const ChunkResults& b) { return a.chunk < b.chunk; });
  const int n = chunks[0].chunks;
  if (n != static_cast<int>(chunks.size()))
    return absl::InvalidArgumentError(
        absl::StrCat("stitch: the take has ", n, " chunks, ", chunks.size(), " were given"));
  TakeStats stats;
  stats.chunks = n;
  for (int k = 0; k < n; ++k) {
    const ChunkResults& c = chunks[k];
    if (c.chunks != n)
      return absl::InvalidArgumentError(absl::StrCat("stitch: chunk ", c.chunk, " is of a take of ",
                                                     c.chunks, " chunks, not ", n));
    if (k > 0 && c.chunk == chunks[k - 1].chunk)
      return absl::InvalidArgumentError(absl::StrCat("stitch: chunk ", c.chunk, " is given twice"));
    if (c.chunk != k) return absl::InvalidArgumentError(absl::StrCat("stitch: no chunk ", k));
    const int64_t previous_end = k > 0 ? chunks[k - 1].end : 0;
    if (c.end - c.first != static_cast<int64_t>(c.results.size()) || c.first > previous_end ||
        c.end <= previous_end || (k == 0 && c.first != 0))
      return absl::InvalidArgumentError(absl::StrCat(
          "stitch: chunk ", k, " holds ", c.results.size(), " results for frames ", c.first, "..",
          c.end - 1, ", which do not follow chunk ", k - 1, "'s (to ", previous_end - 1, ")"));
    stats.ranges.push_back({c.first, c.end});
  }
  for (int k = 0; k < n; ++k) {
    const ChunkResults& c = chunks[k];
    const int64_t own_first = k > 0 ? chunks[k - 1].end : 0;
    for (int64_t p = own_first; p < c.end; ++p) on_result(c.results[p - c.first]);
    if (k == 0) continue;
    double angle = 0, joint = 0;
    const ChunkResults& before = chunks[k - 1];
    for (int64_t p = c.first; p < own_first; ++p)
      Disagreement(before.results[p - before.first], c.results[p - c.first], &angle, &joint);
    stats.overlap_max_angle_rad.push_back(angle);
    stats.overlap_max_joint_m.push_back(joint);
  }
  stats.frames = chunks.back().end;
  stats.servers.resize(n);
  return stats;
}

absl::StatusOr<TakeStats> ScapeClient::FitTake(
    const v1::Rig& rig, const v1::FitOptions& options, const v1::BodyParams& start, int64_t count,
    const FrameSource& frames, const std::function<void(const v1::FrameResult&)>& on_result,
    const TakeOptions& take) {
  if (take.chunks < 1) return absl::InvalidArgumentError("--chunks: must be >= 1");
  if (take.overlap < 0) return absl::InvalidArgumentError("--overlap: must be >= 0");
  if (take.shape_frames < 0) return absl::InvalidArgumentError("take shape frames: must be >= 0");
  if (count < 1) return absl::InvalidArgumentError("the take has no frames");
  if (take.only_chunk < -1 || take.only_chunk >= take.chunks)
    return absl::InvalidArgumentError(
        absl::StrCat("--chunk: must be in [0, ", take.chunks, "), got ", take.only_chunk));
  const int64_t shape_frames =
      take.shape_frames > 0 ? take.shape_frames
                            : (options.has_shape_frames() ? options.shape_frames()
                                                          : SequenceFitOptions().shape_frames);
  // Chunk k owns positions [k·count/chunks, (k+1)·count/chunks) of the take (balanced, none
  // empty); each holds more than the shape frames.
  const int64_t chunks = std::max<int64_t>(
      1, std::min<int64_t>(take.chunks, count / std::max<int64_t>(shape_frames + 1, 1)));
  TakeStats stats;
  stats.frames = count;
  stats.chunks = static_cast<int>(chunks);
  std::vector<std::pair<int64_t, int64_t>> own(chunks);
  std::vector<int64_t> owner_of(count);  // position -> the chunk that owns it
  for (int64_t k = 0; k < chunks; ++k) {
    own[k] = {k * count / chunks, (k + 1) * count / chunks};
    for (int64_t p = own[k].first; p < own[k].second; ++p) owner_of[p] = k;
    stats.ranges.push_back(
        {std::max<int64_t>(0, own[k].first - (k > 0 ? take.overlap : 0)), own[k].second});
  }
  stats.servers.resize(chunks);
  const int64_t one = take.only_chunk;  // the chunk fitted alone, or −1
  if (one >= chunks)
    return absl::InvalidArgumentError(
        absl::StrCat("--chunk ", one, ": a take of ", count, " frames makes only ", chunks,
                     " chunks of more than ", shape_frames, " shape frames each"));

  std::mutex mu;
  std::condition_variable cv;
  std::optional<v1::SequenceState> shared;  // the take's shape, once the first chunk has it
  bool first_failed = false;
  // Per chunk, its results by position in the take (not FrameResult.index: a capture's frame
  // numbers need not start at 0 nor be contiguous); kept until emitted, and the overlap frames
  // (compared at the end) until then.
  std::vector<std::map<int64_t, v1::FrameResult>> results(chunks);
  const auto in_overlap = [&](int64_t k, int64_t p) {
    return k + 1 < chunks && p >= stats.ranges[k + 1].first;
  };
  int64_t next_emit = 0;
  // Emits, in take order, every result now available from the chunk that owns its frame.
  const auto flush = [&] {
    while (next_emit < count) {
      const int64_t k = owner_of[next_emit];
      auto it = results[k].find(next_emit);
      if (it == results[k].end()) break;
      on_result(it->second);
      if (!in_overlap(k, next_emit)) results[k].erase(it);
      ++next_emit;
    }
  };
  std::vector<absl::Status> status(chunks);
  const auto run = [&](int64_t k) {
    const int64_t first = stats.ranges[k].first, n = stats.ranges[k].second - first;
    v1::SequenceState carry;
    if (k > 0) {
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return shared.has_value() || first_failed; });
      if (!shared) {
        status[k] = absl::AbortedError("the take's first chunk failed before its shape");
        return;
      }
      carry = *shared;
    }
    int64_t fitted = 0, received = 0;
    auto s = StreamFrom(
        rig, options, k == 0 ? start : v1::BodyParams(), k == 0 ? nullptr : &carry, n,
        [&, first](int64_t i) { return frames(first + i); },
        [&, k](const v1::FrameResult& r) {
          std::lock_guard<std::mutex> lock(mu);
          // One result per frame, in order: its position is the count so far.
          const int64_t p = first + received++;
          if (!r.has_error()) ++fitted;
          if (k == 0 && !shared && fitted >= shape_frames && r.sequence_shape_size() > 0) {
            shared.emplace();
            *shared->mutable_shape() = r.sequence_shape();
            shared->set_frames_fitted(fitted);
            cv.notify_all();
          }
          if (one >= 0) return on_result(r);
          results[k][p] = r;
          flush();
        },
        {}, 0);
    std::lock_guard<std::mutex> lock(mu);
    if (!s.ok()) {
      status[k] = s.status();
    } else {
      stats.resumes += s->resumes;
      stats.servers[k] = s->servers;
    }
    if (k == 0 && !shared) {
      first_failed = true;
      cv.notify_all();
    }
  };
  if (one > 0) {
    // The take's shape as the first chunk makes it: its shape frames from the take's start.
    int64_t fitted = 0;
    auto s = StreamFrom(
        rig, options, start, nullptr, std::min(shape_frames, own[0].second), frames,
        [&](const v1::FrameResult& r) {
          if (!r.has_error()) ++fitted;
          if (!shared && fitted >= shape_frames && r.sequence_shape_size() > 0) {
            shared.emplace();
            *shared->mutable_shape() = r.sequence_shape();
            shared->set_frames_fitted(fitted);
          }
        },
        {}, 0);
    if (!s.ok())
      return absl::Status(s.status().code(),
                          absl::StrCat("the take's shape (frames 0..", shape_frames - 1,
                                       "): ", s.status().message()));
    if (!shared)
      return absl::FailedPreconditionError(absl::StrCat(
          "the take's shape: only ", fitted, " of its first ", shape_frames,
          " frames fitted; fit chunk 0 (it carries on past them) or the take in one run"));
  }
  std::vector<std::thread> threads;
  if (one >= 0) {
    run(one);
  } else {
    for (int64_t k = 1; k < chunks; ++k) threads.emplace_back(run, k);
    run(0);
  }
  for (std::thread& t : threads) t.join();
  if (one >= 0) {
    if (!status[one].ok())
      return absl::Status(status[one].code(),
                          absl::StrCat("chunk ", one, " (frames ", stats.ranges[one].first, "..",
                                       stats.ranges[one].second - 1, "): ", status[one].message()));
    return stats;
  }
  for (int64_t k = 0; k < chunks; ++k)
    if (!status[k].ok())
      return absl::Status(status[k].code(),
                          absl::StrCat("chunk ", k, " (frames ", stats.ranges[k].first, "..",
                                       stats.ranges[k].second - 1, "): ", status[k].message()));
  if (next_emit != count)
    return absl::InternalError(
        absl::StrCat("the take answered ", next_emit, " of ", count, " frames"));
  // Where the chunks meet: their results of the frames both fitted.
  for (int64_t k = 1; k < chunks; ++k) {
    double angle = 0, joint = 0;
    for (int64_t f = stats.ranges[k].first; f < own[k].first; ++f) {
      const auto a = results[k - 1].find(f), b = results[k].find(f);
      if (a == results[k - 1].end() || b == results[k].end()) continue;
      Disagreement(a->second, b->second, &angle, &joint);
    }
    stats.overlap_max_angle_rad.push_back(angle);
    stats.overlap_max_joint_m.push_back(joint);
  }
  return stats;
}

absl::StatusOr<v1::Job> ScapeClient::SubmitJob(const v1::SubmitJobRequest& request) {
  v1::Job job;
  absl::Status s =
      WithRetries(Safety::kCreates, UnaryCall(&v1::ScapeFitter::Stub::SubmitJob, request, &job));
  if (!s.ok()) return s;
  return job;
}

absl::StatusOr<v1::Job> ScapeClient::GetJob(const std::string& job_id, bool include_results) {
  v1::GetJobRequest request;
  request.set_job_id(job_id);
  request.set_include_results(include_results);
  v1::Job job;
  absl::Status s = OnJobServer(job_id, UnaryCall(&v1::ScapeFitter::Stub::GetJob, request, &job));
  if (!s.ok()) return s;
  return job;
}

absl::StatusOr<v1::Job> ScapeClient::CancelJob(const std::string& job_id) {
  v1::CancelJobRequest request;
  request.set_job_id(job_id);
  v1::Job job;
  absl::Status s = OnJobServer(job_id, UnaryCall(&v1::ScapeFitter::Stub::CancelJob, request, &job));
  if (!s.ok()) return s;
  return job;
}

absl::StatusOr<v1::Job> ScapeClient::WatchJob(
    const std::string& job_id, bool include_results,
    const std::function<void(const v1::JobUpdate&)>& on_update) {
  v1::WatchJobRequest request;
  request.set_job_id(job_id);
  request.set_include_results(include_results);
  v1::Job last;
  absl::Status s = OnJobServer(job_id, [&](Server& server) {
    grpc::ClientContext context;
    Prepare(&context, true);
    std::unique_ptr<grpc::ClientReader<v1::JobUpdate>> reader =
        server.stub->WatchJob(&context, request);
    v1::JobUpdate update;
    while (reader->Read(&update)) {
      last = update.job();
      on_update(update);
    }
    return reader->Finish();
  });
  if (!s.ok()) return s;
  return last;
}

absl::StatusOr<std::vector<v1::Job>> ScapeClient::ListJobs(v1::JobState state, int limit,
                                                           std::vector<std::string>* unreachable) {
  v1::ListJobsRequest request;
  request.set_state(state);
  request.set_limit(limit);
  std::vector<v1::Job> out;
  absl::Status first_error;
  int answered = 0;
  for (Server& server : servers_) {
    grpc::ClientContext context;
    Prepare(&context, true);
    v1::ListJobsResponse response;
    grpc::Status s = server.stub->ListJobs(&context, request, &response);
    if (!s.ok()) {
      if (s.error_code() != grpc::StatusCode::UNAVAILABLE) return Error(server, s);
      if (first_error.ok()) first_error = Error(server, s);
      if (unreachable) unreachable->push_back(server.address);
      continue;
    }
    ++answered;
    for (v1::Job& j : *response.mutable_jobs()) out.push_back(std::move(j));
  }
  if (answered == 0) return first_error;
  return out;
}

absl::Status ScapeClient::CreateSessionOnNext(const v1::CreateSessionRequest& create,
                                              v1::Session* session, size_t* index) {
  return WithRetries(Safety::kCreates,
                     UnaryCall(&v1::ScapeFitter::Stub::CreateSession, create, session), index);
}

absl::StatusOr<v1::RenderResponse> ScapeClient::Render(
    const v1::Rig& rig, const v1::BodyParams& body,
    const std::map<std::string, double>& measurements) {
  v1::CreateSessionRequest create;
  *create.mutable_rig() = rig;
  create.set_label("scape-client render");
  v1::Session session;
  size_t index = 0;
  absl::Status s = CreateSessionOnNext(create, &session, &index);
  if (!s.ok()) return s;
  Server& server = servers_[index];
  v1::RenderRequest request;
  request.set_session_id(session.session_id());
  *request.mutable_body() = body;
  request.mutable_measurements()->insert(measurements.begin(), measurements.end());
  v1::RenderResponse response;
  grpc::Status status;
  {
    grpc::ClientContext context;
    Prepare(&context, true);
    status = server.stub->Render(&context, request, &response);
  }
  grpc::ClientContext close_context;
  Prepare(&close_context, true);
  v1::CloseSessionRequest close;
  close.set_session_id(session.session_id());
  v1::CloseSessionResponse closed;
  server.stub->CloseSession(&close_context, close, &closed);
  if (!status.ok()) return Error(server, status);
  return response;
}

int ExitCode(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kOk:
      return 0;
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kOutOfRange:
      return 2;
    case absl::StatusCode::kNotFound:
      return 3;
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
      return 4;
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kPermissionDenied:
      return 5;
    case absl::StatusCode::kResourceExhausted:
      return 6;
    case absl::StatusCode::kFailedPrecondition:
      return 7;
    case absl::StatusCode::kCancelled:
      return 8;
    default:
      return 1;
  }
}

}  // namespace scape::client
