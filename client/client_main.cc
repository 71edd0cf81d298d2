// scape-client: the command-line client of scaped.
//
//   scape-client [--server host:port ...] [--token-file F] [--tls-ca F --tls-cert F --tls-key F]
//                [--timeout S] [--retries N] COMMAND
//   info [--template]                       the daemon's model and limits (JSON)
//   metrics                                  the daemon's counters (JSON)
//   health [--service S]                     grpc.health.v1 of every daemon given: exit 0 when all
//                                            are SERVING, 4 otherwise (container health checks)
//   fit    --capture DIR | --rig rig.json|--intri I --extri E --frames DIR   [fit options]
//          [--out DIR [--overlays] [--no-meshes] [--no-bvh]]   one Fit call; results in the layout
//          of `scape fit` (frames.jsonl, meshes/, motion.bvh, overlays/, summary.json)
//   stream (same) [--chunks K --overlap N]   through StreamFit, with a progress bar and a line per
//                                            frame on stderr; a take split into K chunks fitted at
//                                            once on the daemons given; with --chunk I --out DIR
//                                            only chunk I, into DIR/chunk.jsonl
//   stitch [--capture DIR] --out DIR CHUNK.jsonl...   the take from its chunks' files
//   job submit (same inputs and options) [--meshes --bvh --overlays]   prints the job (JSON)
//   job watch ID [--out DIR ... --capture DIR]   progress until it ends; results → DIR
//   job get ID [--results] [--out DIR ...] | job cancel ID | job list [--state S] [--limit N]
//   render --rig rig.json|--intri --extri [--body body.json] [--measure name=value,...] --out DIR
//                                                                      silhouettes of a body
// The summary (JSON) goes to stdout, progress and errors (`scape-client: error: ...`) to stderr.
// Exit codes: see ExitCode in client/scape_client.h (0 ok, 2 bad input, 3 not found, 4 no daemon
// reachable or deadline, 5 unauthenticated, 6 at capacity, 7 failed precondition, 8 cancelled, 1
// other).

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <google/protobuf/util/json_util.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/client_io.h"
#include "client/fit_flags.h"
#include "client/scape_client.h"
#include "core/measure/shape_controls.h"
#include "core/util/file_io.h"
#include "core/util/progress.h"
#include "core/util/status_macros.h"
#include "proto/service_convert.h"

namespace scape::client {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using SteadyClock = std::chrono::steady_clock;

// The fit flags given on the command line as a request's options (only those: the daemon's
// defaults fill the rest). InvalidArgument naming the flag for a negative count.
absl::StatusOr<v1::FitOptions> RequestOptions(const FitFlags& f) {
  v1::FitOptions o;
  absl::Status bad;
  // The value of a flag that was given; records a negative one.
  const auto count = [&](const char* flag, int value) -> bool {
    if (!f.Given(flag)) return false;
    if (value < 0 && bad.ok())
      bad = absl::InvalidArgumentError(absl::StrCat(flag, ": must be >= 0, got ", value));
    return value >= 0;
  };
  if (count("--particles", f.particles)) o.mutable_cold()->set_particles(f.particles);
  if (count("--layers", f.layers)) o.mutable_cold()->set_layers(f.layers);
  if (count("--track-particles", f.track_particles))
    o.mutable_track()->set_particles(f.track_particles);
  if (count("--track-layers", f.track_layers)) o.mutable_track()->set_layers(f.track_layers);
  if (count("--threads", f.threads)) o.set_threads(f.threads);
  if (count("--betas", f.betas)) o.set_betas(f.betas);
  if (f.Given("--seed")) o.set_seed(f.seed);
  if (f.Given("--time-budget")) o.set_frame_time_budget_s(f.time_budget_s);
  if (count("--shape-frames", f.shape_frames)) o.set_shape_frames(f.shape_frames);
  if (count("--shape-rounds", f.shape_rounds)) o.set_shape_rounds(f.shape_rounds);
  if (f.Given("--motion-prior")) o.set_motion_prior_stddev(f.motion_prior);
  if (f.Given("--motion-prediction")) o.set_motion_prediction(f.motion_prediction);
  if (count("--supersample", f.supersample)) o.set_supersample(f.supersample);
  if (count("--cold-restarts", f.cold_restarts)) o.set_cold_restarts(f.cold_restarts);
  if (count("--refine-sweeps", f.refine_sweeps))
    o.mutable_cold()->set_refine_sweeps(f.refine_sweeps);
  if (count("--track-refine-sweeps", f.track_refine_sweeps))
    o.mutable_track()->set_refine_sweeps(f.track_refine_sweeps);
  if (count("--outline-iterations", f.outline_iterations))
    o.mutable_cold()->set_outline_iterations(f.outline_iterations);
  if (count("--track-outline-iterations", f.track_outline_iterations))
    o.mutable_track()->set_outline_iterations(f.track_outline_iterations);
  if (f.plain) o.set_hierarchical(false);
  if (f.no_jumps) o.set_kinematic_jumps(false);
  if (!bad.ok()) return bad;
  auto known = f.KnownMeasurements();
  if (!known.ok()) return known.status();
  for (const auto& [name, value] : *known) (*o.mutable_known_measurements())[name] = value;
  return o;
}

struct InputFlags {
  SequenceInput input;
  double fps = 30;
  void Add(CLI::App* c, bool required) {
    c->add_option("--capture", input.capture,
                  "capture folder (rig.json, frames/, ground_truth.json)");
    c->add_option("--rig", input.rig, "rig.json (instead of --capture)");
    c->add_option("--intri", input.intri, "OpenCV intri.yml (with --extri)");
    c->add_option("--extri", input.extri, "OpenCV extri.yml");
    c->add_option("--frames", input.frames, "folder of <frame:06d>/<camera>.png");
    c->add_option("--first", input.first, "first frame of the listing to send")
        ->capture_default_str();
    c->add_option("--count", input.count, "frames to send (0: all)")->capture_default_str();
    c->add_option("--fps", fps, "frame rate: timestamps and BVH frame time")->capture_default_str();
  }
};

// With --out: frames.jsonl, meshes/, motion.bvh, motion.glb, measurements.csv and summary.json
// (as `scape fit`), overlays/ and report.html on request.
struct OutputFlags {
  OutputOptions out;
  bool no_evaluate = false, no_meshes = false, no_bvh = false;
  void Add(CLI::App* c) {
    c->add_option("--out", out.out,
                  "output folder (frames.jsonl, meshes/, motion.bvh, overlays/, summary.json)");
    c->add_flag("--no-meshes", no_meshes, "no meshes/<frame>.ply");
    c->add_flag("--no-bvh", no_bvh, "no motion.bvh");
    c->add_flag("--overlays", out.overlays, "write overlays/<frame>/<camera>.png");
    c->add_flag("--report", out.report,
                "write report.html (figures, charts, measurements, overlays; implies --overlays)");
    c->add_flag("--no-evaluate", no_evaluate, "skip the accuracy against ground_truth.json");
  }
  // After parsing.
  void Resolve() {
    out.meshes = !out.out.empty() && !no_meshes;
    out.bvh = !out.out.empty() && !no_bvh;
    out.overlays = out.overlays || out.report;
  }
};

std::string ToJson(const google::protobuf::Message& m) {
  std::string s;
  google::protobuf::util::JsonPrintOptions o;
  o.add_whitespace = true;
  o.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(m, &s, o);
  return s;
}

// A problem with the local input (files, flags): exit code 2 whatever core called it.
absl::Status Local(const absl::Status& status) {
  return status.ok() ? status : absl::InvalidArgumentError(status.message());
}

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "scape-client: error: %s\n", std::string(status.message()).c_str());
  return ExitCode(status);
}

// The progress line on stderr when it is a terminal and `enabled` (no --no-progress).
ProgressDisplay::Options ProgressOptions(bool enabled) {
  ProgressDisplay::Options o;
  o.enabled = enabled;
  return o;
}

absl::StatusOr<std::unique_ptr<ResultWriter>> MakeWriter(ScapeClient& client,
                                                         const OutputFlags& out,
                                                         const LocalSequence* seq) {
  const bool evaluate = !out.no_evaluate && seq && seq->ground_truth.has_value();
  absl::StatusOr<v1::ModelInfo> info = client.GetModelInfo(out.out.NeedsTemplate(evaluate));
  if (!info.ok()) return info.status();
  return ResultWriter::Create(out.out, *info, seq, evaluate);
}

int RunFit(ScapeClient& client, const InputFlags& in, const FitFlags& fit, const OutputFlags& out) {
  auto options = RequestOptions(fit);
  if (!options.ok()) return Fail(options.status());
  auto seq = LoadSequence(in.input);
  if (!seq.ok()) return Fail(Local(seq.status()));
  auto writer = MakeWriter(client, out, &*seq);
  if (!writer.ok()) return Fail(writer.status());
  v1::FitRequest request;
  RigToProto(seq->rig, request.mutable_rig());
  *request.mutable_options() = std::move(*options);
  out.out.Request(request.mutable_options(), !out.no_evaluate && seq->ground_truth.has_value());
  for (int i = 0; i < static_cast<int>(seq->frames.size()); ++i) {
    auto frame = ReadFrame(*seq, i, in.fps);
    if (!frame.ok()) return Fail(Local(frame.status()));
    *request.add_frames() = std::move(*frame);
  }
  auto response = client.Fit(request);
  if (!response.ok()) return Fail(response.status());
  for (const v1::FrameResult& r : response->results()) {
    if (absl::Status s = (*writer)->Add(r); !s.ok()) return Fail(s);
    std::fprintf(stderr, "%s\n", (*writer)->Describe(r).c_str());
  }
  auto summary = (*writer)->Finish({{"capture", in.input.capture}, {"out", out.out.out}});
  if (!summary.ok()) return Fail(summary.status());
  std::cout << summary->dump(2) << "\n";
  return (*writer)->failed() > 0 ? 1 : 0;
}

// A SequenceShape's figures as the summary's posture_invariant_shape (core/capture/fit_output.h's
// SequenceShapeJson and the daemon's seconds; the vertices stay in the message).
nlohmann::json ShapeJson(const v1::SequenceShape& shape) {
  nlohmann::json measurements = nlohmann::json::object(), spread = nlohmann::json::object();
  for (const v1::Measurement& m : shape.measurements()) measurements[m.name()] = m.value();
  for (const v1::Measurement& m : shape.spread()) spread[m.name()] = m.value();
  return {{"frames", shape.frames()},
          {"measurements", measurements},
          {"spread", spread},
          {"variation_mm", shape.variation_mm()},
          {"variation_sd_mm", shape.variation_sd_mm()},
          {"seconds", shape.seconds()}};
}

absl::StatusOr<std::optional<LocalSequence>> OptionalSequence(const InputFlags& in) {
  if (in.input.capture.empty() && in.input.frames.empty()) return std::optional<LocalSequence>();
  auto seq = LoadSequence(in.input);
  if (!seq.ok()) return seq.status();
  return std::optional<LocalSequence>(std::move(*seq));
}

// The first line of a chunk file: which chunk of which take, and its frames.
json ChunkHeader(const ChunkResults& c) {
  return {{"chunk", c.chunk}, {"chunks", c.chunks}, {"first", c.first}, {"end", c.end}};
}

// One chunk of a take (TakeOptions::only_chunk), e.g. one pod of a Kubernetes Indexed Job: its
// results (overlap frames included) to OUT/chunk.jsonl, a header line and then one FrameResult
// (protobuf JSON) a line, written whole or not at all; `scape-client stitch` makes the take of
// them.
int RunChunk(ScapeClient& client, const v1::Rig& rig, const v1::FitOptions& options, int64_t n,
             const FrameSource& source, const TakeOptions& take, const OutputFlags& out,
             ProgressDisplay& progress) {
  if (out.out.out.empty())
    return Fail(absl::InvalidArgumentError("--chunk: needs --out (where chunk.jsonl goes)"));
  ChunkResults chunk;
  std::atomic<int64_t> evaluations{0};
  auto took = client.FitTake(
      rig, options, v1::BodyParams(), n, source,
      [&](const v1::FrameResult& r) {
        chunk.results.push_back(r);
        evaluations += r.evaluations();
        progress.Update(static_cast<int64_t>(chunk.results.size()), evaluations);
      },
      take);
  progress.End();
  if (!took.ok()) return Fail(took.status());
  chunk.chunk = take.only_chunk;
  chunk.chunks = took->chunks;
  std::tie(chunk.first, chunk.end) = took->ranges[take.only_chunk];
  std::string text = ChunkHeader(chunk).dump() + "\n";
  google::protobuf::util::JsonPrintOptions o;
  o.preserve_proto_field_names = true;
  for (const v1::FrameResult& r : chunk.results) {
    std::string line;
    if (!google::protobuf::util::MessageToJsonString(r, &line, o).ok())
      return Fail(absl::InternalError("a result could not be written as JSON"));
    text += line + "\n";
  }
  std::error_code ec;
  fs::create_directories(out.out.out, ec);
  const std::string path = (fs::path(out.out.out) / "chunk.jsonl").string();
  if (absl::Status s = WriteFileAtomically(path, text); !s.ok()) return Fail(s);
  json summary = ChunkHeader(chunk);
  summary["frames"] = chunk.results.size();
  summary["servers"] = took->servers[take.only_chunk];
  summary["resumes"] = took->resumes;
  summary["file"] = path;
  std::cout << summary.dump(2) << "\n";
  int failed = 0;
  for (const v1::FrameResult& r : chunk.results) failed += r.has_error();
  return failed > 0 ? 1 : 0;
}

// A chunk file RunChunk wrote; errors name the file and its line.
absl::StatusOr<ChunkResults> ReadChunk(const std::string& path) {
  SCAPE_ASSIGN_OR_RETURN(const std::string text, ReadFileBytes(path));
  std::istringstream lines(text);
  std::string line;
  ChunkResults c;
  if (!std::getline(lines, line))
    return absl::InvalidArgumentError(absl::StrCat(path, ": empty (not a chunk file)"));
  try {
    const json h = json::parse(line);
    c.chunk = h.at("chunk").get<int>();
    c.chunks = h.at("chunks").get<int>();
    c.first = h.at("first").get<int64_t>();
    c.end = h.at("end").get<int64_t>();
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": line 1: not a chunk header (chunk, chunks, first, end): ", e.what()));
  }
  for (int number = 2; std::getline(lines, line); ++number) {
    if (line.empty()) continue;
    v1::FrameResult r;
    if (const auto s = google::protobuf::util::JsonStringToMessage(line, &r); !s.ok())
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": line ", number, ": not a FrameResult: ", std::string(s.message())));
    c.results.push_back(std::move(r));
  }
  return c;
}

// The take from its chunks' files, written as `stream --chunks` writes it.
int RunStitch(ScapeClient& client, const std::vector<std::string>& files, const InputFlags& in,
              const OutputFlags& out) {
  auto seq = OptionalSequence(in);
  if (!seq.ok()) return Fail(Local(seq.status()));
  std::vector<ChunkResults> chunks;
  for (const std::string& f : files) {
    auto c = ReadChunk(f);
    if (!c.ok()) return Fail(Local(c.status()));
    chunks.push_back(std::move(*c));
  }
  // The take is checked whole before anything is written.
  std::vector<v1::FrameResult> take;
  auto stats = StitchTake(std::move(chunks), [&](const v1::FrameResult& r) { take.push_back(r); });
  if (!stats.ok()) return Fail(Local(stats.status()));
  auto writer = MakeWriter(client, out, *seq ? &**seq : nullptr);
  if (!writer.ok()) return Fail(writer.status());
  for (const v1::FrameResult& r : take)
    if (absl::Status s = (*writer)->Add(r); !s.ok()) return Fail(s);
  auto summary = (*writer)->Finish({{"capture", in.input.capture}, {"out", out.out.out}});
  if (!summary.ok()) return Fail(summary.status());
  (*summary)["chunks"] = stats->ranges;
  (*summary)["overlap_max_joint_angle_rad"] = stats->overlap_max_angle_rad;
  (*summary)["overlap_max_joint_distance_m"] = stats->overlap_max_joint_m;
  std::cout << summary->dump(2) << "\n";
  return (*writer)->failed() > 0 ? 1 : 0;
}

int RunStream(ScapeClient& client, const InputFlags& in, const FitFlags& fit,
              const OutputFlags& out, bool progress_bar, int shape_frames,
              const TakeOptions& take) {
  if (take.chunks > 1 && shape_frames > 0)
    return Fail(absl::InvalidArgumentError(
        "--posture-invariant-shape: not with --chunks > 1 (no one session sees the whole take)"));
  auto requested = RequestOptions(fit);
  if (!requested.ok()) return Fail(requested.status());
  auto seq = LoadSequence(in.input);
  if (!seq.ok()) return Fail(Local(seq.status()));
  auto writer = MakeWriter(client, out, &*seq);
  if (!writer.ok()) return Fail(writer.status());
  v1::Rig rig;
  RigToProto(seq->rig, &rig);
  v1::FitOptions options = std::move(*requested);
  out.out.Request(&options, !out.no_evaluate && seq->ground_truth.has_value());
  const int64_t n = static_cast<int64_t>(seq->frames.size());
  ProgressDisplay progress("stream", "frames", n, ProgressOptions(progress_bar));
  absl::Status write_error;
  const auto t0 = SteadyClock::now();
  const FrameSource source = [&](int64_t i) -> absl::StatusOr<v1::Frame> {
    auto f = ReadFrame(*seq, static_cast<int>(i), in.fps);
    if (!f.ok()) return Local(f.status());
    return f;
  };
  std::atomic<int64_t> done{0}, evaluations{0};
  const auto on_result = [&](const v1::FrameResult& r) {
    absl::Status s = (*writer)->Add(r);
    if (!s.ok() && write_error.ok()) write_error = s;
    evaluations += r.evaluations();
    progress.Line((*writer)->Describe(r));
    progress.Update(++done, evaluations);
  };
  if (take.only_chunk >= 0) return RunChunk(client, rig, options, n, source, take, out, progress);
  if (take.chunks > 1) {
    auto took = client.FitTake(rig, options, v1::BodyParams(), n, source, on_result, take);
    progress.End();
    if (!took.ok()) return Fail(took.status());
    if (!write_error.ok()) return Fail(write_error);
    auto summary = (*writer)->Finish({{"capture", in.input.capture}, {"out", out.out.out}});
    if (!summary.ok()) return Fail(summary.status());
    const double seconds = std::chrono::duration<double>(SteadyClock::now() - t0).count();
    (*summary)["wall_seconds"] = seconds;
    (*summary)["frames_per_second"] = seconds > 0 ? n / seconds : 0;
    (*summary)["chunks"] = took->ranges;
    (*summary)["servers"] = took->servers;
    (*summary)["resumes"] = took->resumes;
    (*summary)["overlap_max_joint_angle_rad"] = took->overlap_max_angle_rad;
    (*summary)["overlap_max_joint_distance_m"] = took->overlap_max_joint_m;
    std::cout << summary->dump(2) << "\n";
    return (*writer)->failed() > 0 ? 1 : 0;
  }
  auto stats = client.StreamSequence(
      rig, options, v1::BodyParams(), n, source, on_result,
      [&](int64_t sent, int64_t) { progress.SetLabel(absl::StrCat("stream (", sent, " sent)")); },
      shape_frames);
  progress.End();
  if (!stats.ok()) return Fail(stats.status());
  if (!write_error.ok()) return Fail(write_error);
  auto summary = (*writer)->Finish({{"capture", in.input.capture}, {"out", out.out.out}});
  if (!summary.ok()) return Fail(summary.status());
  // The stream's wall time, without the daemon's making of the shape at the close.
  const double seconds = std::chrono::duration<double>(SteadyClock::now() - t0).count() -
                         (stats->shape ? stats->shape->seconds() : 0.0);
  (*summary)["wall_seconds"] = seconds;
  (*summary)["frames_per_second"] = seconds > 0 ? n / seconds : 0;
  (*summary)["servers"] = stats->servers;
  (*summary)["resumes"] = stats->resumes;
  if (stats->shape) (*summary)["posture_invariant_shape"] = ShapeJson(*stats->shape);
  if (!stats->shape_error.empty()) {
    (*summary)["posture_invariant_shape_error"] = stats->shape_error;
    std::fprintf(stderr, "scape-client: no posture-invariant shape: %s\n",
                 stats->shape_error.c_str());
  }
  std::cout << summary->dump(2) << "\n";
  return (*writer)->failed() > 0 ? 1 : 0;
}

int RunJobSubmit(ScapeClient& client, const InputFlags& in, const FitFlags& fit,
                 const std::string& label, const OutputFlags& out) {
  auto options = RequestOptions(fit);
  if (!options.ok()) return Fail(options.status());
  auto seq = LoadSequence(in.input);
  if (!seq.ok()) return Fail(Local(seq.status()));
  v1::SubmitJobRequest request;
  RigToProto(seq->rig, request.mutable_rig());
  *request.mutable_options() = std::move(*options);
  out.out.Request(request.mutable_options(), !out.no_evaluate && seq->ground_truth.has_value());
  request.set_label(label);
  for (int i = 0; i < static_cast<int>(seq->frames.size()); ++i) {
    auto frame = ReadFrame(*seq, i, in.fps);
    if (!frame.ok()) return Fail(Local(frame.status()));
    *request.add_frames() = std::move(*frame);
  }
  auto job = client.SubmitJob(request);
  if (!job.ok()) return Fail(job.status());
  std::cout << ToJson(*job);
  return 0;
}

int JobExit(const v1::Job& job) {
  switch (job.state()) {
    case v1::JOB_STATE_SUCCEEDED:
      return 0;
    case v1::JOB_STATE_CANCELLED:
      return 8;
    case v1::JOB_STATE_FAILED:
      return 1;
    default:
      return 0;
  }
}

int RunJobWatch(ScapeClient& client, const std::string& id, const InputFlags& in,
                const OutputFlags& out) {
  auto seq = OptionalSequence(in);
  if (!seq.ok()) return Fail(Local(seq.status()));
  const LocalSequence* s = *seq ? &**seq : nullptr;
  std::unique_ptr<ResultWriter> writer;
  const bool want_results = !out.out.out.empty() || (s && s->ground_truth && !out.no_evaluate);
  if (want_results) {
    auto w = MakeWriter(client, out, s);
    if (!w.ok()) return Fail(w.status());
    writer = std::move(*w);
  }
  absl::Status write_error;
  ProgressDisplay progress("job", "frames", 0, ProgressOptions(false));  // its lines only
  auto job = client.WatchJob(id, want_results, [&](const v1::JobUpdate& u) {
    for (const v1::FrameResult& r : u.new_results()) {
      absl::Status st = writer->Add(r);
      if (!st.ok() && write_error.ok()) write_error = st;
      progress.Line(writer->Describe(r));
    }
    const v1::Job& j = u.job();
    progress.Line(
        absl::StrFormat("job %s: %s, %d/%d frames; frame %d %s layer %d/%d, best cost %.4f",
                        j.job_id(), v1::JobState_Name(j.state()), j.frames_done(), j.frames_total(),
                        j.progress().frame_index(), j.progress().stage(), j.progress().layer(),
                        j.progress().layers(), j.progress().best_cost()));
  });
  if (!job.ok()) return Fail(job.status());
  if (!write_error.ok()) return Fail(write_error);
  json summary = json::object();
  if (writer) {
    auto sum = writer->Finish({{"capture", in.input.capture}, {"out", out.out.out}});
    if (!sum.ok()) return Fail(sum.status());
    summary = *sum;
  }
  summary["job"] = json::parse(ToJson(*job));
  std::cout << summary.dump(2) << "\n";
  return JobExit(*job);
}

int RunJobGet(ScapeClient& client, const std::string& id, bool results, const InputFlags& in,
              const OutputFlags& out) {
  auto seq = OptionalSequence(in);
  if (!seq.ok()) return Fail(Local(seq.status()));
  const LocalSequence* s = *seq ? &**seq : nullptr;
  const bool write = !out.out.out.empty();
  auto job = client.GetJob(id, results || write);
  if (!job.ok()) return Fail(job.status());
  if (!write) {
    std::cout << ToJson(*job);
    return 0;
  }
  auto writer = MakeWriter(client, out, s);
  if (!writer.ok()) return Fail(writer.status());
  for (const v1::FrameResult& r : job->results())
    if (absl::Status st = (*writer)->Add(r); !st.ok()) return Fail(st);
  auto summary = (*writer)->Finish({{"capture", in.input.capture}, {"out", out.out.out}});
  if (!summary.ok()) return Fail(summary.status());
  job->clear_results();
  (*summary)["job"] = json::parse(ToJson(*job));
  std::cout << summary->dump(2) << "\n";
  return 0;
}

absl::StatusOr<v1::JobState> ParseState(const std::string& s) {
  if (s.empty() || s == "all") return v1::JOB_STATE_UNSPECIFIED;
  std::string upper = "JOB_STATE_";
  for (char c : s) upper += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  v1::JobState state;
  if (!v1::JobState_Parse(upper, &state))
    return absl::InvalidArgumentError(absl::StrCat(
        "--state: \"", s, "\" is not queued, running, succeeded, failed, cancelled or all"));
  return state;
}

int RunRender(ScapeClient& client, const InputFlags& in, const std::string& body_file,
              const std::string& measure, const std::string& out) {
  auto rig = ReadRig(in.input.rig, in.input.intri, in.input.extri);
  if (!rig.ok()) return Fail(Local(rig.status()));
  v1::BodyParams body;
  if (!body_file.empty()) {
    auto b = ReadBodyJson(body_file);
    if (!b.ok()) return Fail(Local(b.status()));
    body = std::move(*b);
  }
  v1::Rig r;
  RigToProto(*rig, &r);
  std::map<std::string, double> measurements;
  if (!measure.empty()) {
    auto parsed = ParseControlValues(measure);
    if (!parsed.ok())
      return Fail(Local(
          absl::InvalidArgumentError(absl::StrCat("--measure: ", parsed.status().message()))));
    measurements = std::move(*parsed);
  }
  auto response = client.Render(r, body, measurements);
  if (!response.ok()) return Fail(response.status());
  std::error_code ec;
  fs::create_directories(out, ec);
  json views = json::array();
  for (const v1::Silhouette& v : response->views()) {
    const std::string path = (fs::path(out) / (v.camera() + ".png")).string();
    if (absl::Status s = WriteFileBytes(path, v.png()); !s.ok()) return Fail(s);
    views.push_back(
        {{"camera", v.camera()}, {"file", path}, {"foreground_pixels", v.foreground_pixels()}});
  }
  json printed = {{"views", views}};
  if (response->measured_size() > 0) {
    printed["measured"] = json::object();
    for (const auto& [name, value] : response->measured()) printed["measured"][name] = value;
  }
  std::cout << printed.dump(2) << "\n";
  return 0;
}

}  // namespace

int Main(int argc, char** argv) {
  CLI::App app{"scape-client: fit bodies to silhouettes on scaped daemons"};
  app.require_subcommand(1);
  ClientOptions options;
  std::vector<std::string> servers;
  std::string token_file;
  app.add_option("--server", servers,
                 "daemon host:port (repeat or comma-separate for several, "
                 "used round robin)")
      ->delimiter(',');
  app.add_option("--token", options.token, "bearer token");
  app.add_option("--token-file", token_file, "file whose first line is the bearer token");
  app.add_flag("--tls", options.tls, "TLS with the system's roots");
  app.add_option("--tls-ca", options.tls_ca_file, "CA of the daemon's certificate (PEM)");
  app.add_option("--tls-cert", options.tls_cert_file, "client certificate (PEM, mutual TLS)");
  app.add_option("--tls-key", options.tls_key_file, "client key (PEM)");
  app.add_option("--tls-server-name", options.tls_server_name,
                 "name to check the daemon's certificate against");
  app.add_option("--timeout", options.timeout_s, "deadline of each call, seconds (0: none)")
      ->capture_default_str();
  app.add_option("--retries", options.retries, "further tries of safe calls on other daemons")
      ->capture_default_str();

  CLI::App* info = app.add_subcommand("info", "the daemon's model and limits (JSON)");
  bool with_template = false;
  info->add_flag("--template", with_template, "include the template mesh");
  CLI::App* metrics = app.add_subcommand("metrics", "the daemon's counters (JSON)");
  CLI::App* health = app.add_subcommand(
      "health", "grpc.health.v1 of every daemon: exit 0 when all are SERVING, 4 otherwise");
  std::string health_service;
  health->add_option("--service", health_service,
                     "service to ask about (\"\": the whole daemon; scape.v1.ScapeFitter)");

  CLI::App* fit = app.add_subcommand("fit", "fit a sequence with one Fit call");
  InputFlags fit_in;
  FitFlags fit_opts;
  OutputFlags fit_out;
  fit_in.Add(fit, true);
  fit_opts.Add(fit, FitFlagSet::kService);
  fit_out.Add(fit);

  CLI::App* stream = app.add_subcommand("stream", "fit a sequence through StreamFit");
  InputFlags stream_in;
  FitFlags stream_opts;
  OutputFlags stream_out;
  bool no_progress = false;
  stream_in.Add(stream, true);
  stream_opts.Add(stream, FitFlagSet::kService);
  stream_out.Add(stream);
  stream->add_flag("--no-progress", no_progress, "no progress bar");
  int shape_frames = 0;
  stream
      ->add_option("--posture-invariant-shape", shape_frames,
                   "ask the daemon, when the session closes, for the sequence's "
                   "posture-invariant shape from this many frames (0: none; at most "
                   "Limits.max_shape_frames); in the summary")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  TakeOptions take;
  stream
      ->add_option("--chunks", take.chunks,
                   "split the take into this many chunks fitted at once on the daemons given, "
                   "from the shape of its first frames (1: one stream)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  stream
      ->add_option("--overlap", take.overlap,
                   "frames each chunk fits again before its own first (compared in the summary)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  stream->add_option("--chunk", take.only_chunk,
                     "fit only this chunk of the --chunks (from 0; e.g. a Kubernetes Indexed Job's "
                     "$JOB_COMPLETION_INDEX): its results to OUT/chunk.jsonl, for stitch");

  CLI::App* stitch = app.add_subcommand(
      "stitch", "the take from its chunks' files (stream --chunk), written as stream --chunks");
  std::vector<std::string> chunk_files;
  InputFlags stitch_in;
  OutputFlags stitch_out;
  stitch->add_option("chunks", chunk_files, "OUT/chunk.jsonl of every chunk")->required();
  stitch_in.Add(stitch, false);
  stitch_out.Add(stitch);

  CLI::App* job = app.add_subcommand("job", "batch jobs");
  job->require_subcommand(1);
  CLI::App* submit = job->add_subcommand("submit", "submit a sequence as a job");
  InputFlags submit_in;
  FitFlags submit_opts;
  OutputFlags submit_out;
  std::string label;
  submit_in.Add(submit, true);
  submit_opts.Add(submit, FitFlagSet::kService);
  submit->add_option("--label", label, "free text");
  // The results a job keeps on the daemon carry meshes and silhouettes only when asked for.
  submit->add_flag("--meshes", submit_out.out.meshes, "results carry meshes (for job watch/get)");
  submit->add_flag("--bvh", submit_out.out.bvh, "results carry the BVH skeleton's offsets");
  submit->add_flag("--overlays", submit_out.out.overlays, "results carry the fitted silhouettes");
  std::string job_id;
  CLI::App* watch = job->add_subcommand("watch", "follow a job until it ends");
  InputFlags watch_in;
  OutputFlags watch_out;
  watch->add_option("job_id", job_id, "the job")->required();
  watch_in.Add(watch, false);
  watch_out.Add(watch);
  CLI::App* get = job->add_subcommand("get", "a job's state (and results)");
  InputFlags get_in;
  OutputFlags get_out;
  bool results = false;
  get->add_option("job_id", job_id, "the job")->required();
  get->add_flag("--results", results, "include the results");
  get_in.Add(get, false);
  get_out.Add(get);
  CLI::App* cancel = job->add_subcommand("cancel", "cancel a job");
  cancel->add_option("job_id", job_id, "the job")->required();
  CLI::App* list = job->add_subcommand("list", "the daemons' jobs");
  std::string state = "all";
  int limit = 0;
  list->add_option("--state", state, "queued, running, succeeded, failed, cancelled or all")
      ->capture_default_str();
  list->add_option("--limit", limit, "at most this many per daemon (0: all)");

  CLI::App* render = app.add_subcommand("render", "silhouettes of a body in a rig");
  InputFlags render_in;
  std::string body_file, render_out;
  render->add_option("--rig", render_in.input.rig, "rig.json");
  render->add_option("--intri", render_in.input.intri, "OpenCV intri.yml (with --extri)");
  render->add_option("--extri", render_in.input.extri, "OpenCV extri.yml");
  render->add_option("--body", body_file, "body JSON (betas, body_pose, global_orient, transl)");
  std::string render_measure;
  render->add_option("--measure", render_measure,
                     "the body's shape from measurements, name=value,... (the model's controls: "
                     "scape-client info)");
  render->add_option("--out", render_out, "folder for <camera>.png")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  for (OutputFlags* o : {&fit_out, &stream_out, &watch_out, &get_out, &stitch_out}) o->Resolve();
  options.servers = servers.empty() ? std::vector<std::string>{"127.0.0.1:50051"} : servers;
  if (!token_file.empty()) {
    auto text = ReadFileBytes(token_file);
    if (!text.ok()) return Fail(Local(text.status()));
    options.token = text->substr(0, text->find_first_of("\r\n"));
  }
  auto client = ScapeClient::Create(options);
  if (!client.ok()) return Fail(client.status());
  ScapeClient& c = **client;

  if (*info) {
    auto i = c.GetModelInfo(with_template);
    if (!i.ok()) return Fail(i.status());
    std::cout << ToJson(*i);
    return 0;
  }
  if (*health) {
    int serving = 0;
    for (int i = 0; i < c.num_servers(); ++i) {
      absl::StatusOr<bool> h = c.Health(i, health_service);
      const char* state = !h.ok() ? "UNREACHABLE" : (*h ? "SERVING" : "NOT_SERVING");
      std::printf("%s %s%s%s\n", c.ServerLabel(i).c_str(), state, h.ok() ? "" : ": ",
                  h.ok() ? "" : std::string(h.status().message()).c_str());
      serving += h.ok() && *h;
    }
    return serving == c.num_servers() ? 0 : 4;
  }
  if (*metrics) {
    auto m = c.GetMetrics();
    if (!m.ok()) return Fail(m.status());
    std::cout << ToJson(*m);
    return 0;
  }
  if (*fit) return RunFit(c, fit_in, fit_opts, fit_out);
  if (*stream)
    return RunStream(c, stream_in, stream_opts, stream_out, !no_progress, shape_frames, take);
  if (*stitch) return RunStitch(c, chunk_files, stitch_in, stitch_out);
  if (*submit) return RunJobSubmit(c, submit_in, submit_opts, label, submit_out);
  if (*watch) return RunJobWatch(c, job_id, watch_in, watch_out);
  if (*get) return RunJobGet(c, job_id, results, get_in, get_out);
  if (*cancel) {
    auto j = c.CancelJob(job_id);
    if (!j.ok()) return Fail(j.status());
    std::cout << ToJson(*j);
    return 0;
  }
  if (*list) {
    auto s = ParseState(state);
    if (!s.ok()) return Fail(s.status());
    std::vector<std::string> unreachable;
    auto jobs = c.ListJobs(*s, limit, &unreachable);
    if (!jobs.ok()) return Fail(jobs.status());
    json out = json::array();
    for (const v1::Job& j : *jobs) out.push_back(json::parse(ToJson(j)));
    for (const std::string& u : unreachable)
      std::fprintf(stderr, "scape-client: warning: %s did not answer\n", u.c_str());
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  if (*render) return RunRender(c, render_in, body_file, render_measure, render_out);
  return 2;
}

}  // namespace scape::client

int main(int argc, char** argv) { return scape::client::Main(argc, argv); }
