// Frames per second through scaped against fitting in-process (issue 6 §7), with 1 and 4
// concurrent streams: the same frames, the same fit options (so the same evaluations), the same
// number of fitting threads. In-process: one SequenceFitter per stream, each on its own thread,
// fed the masks directly. Daemon: an in-process scape::server::Daemon on a loopback port with one
// worker per stream, each stream a session fed PNGs through StreamFit by its own client thread
// (gRPC, PNG decoding, validation and result conversion included). Each configuration runs
// --repeats times, interleaved, and the best run of each side is kept (the machine may be shared).
//
//   build/bench/daemon_bench [--model out/default.scape] [--frames 6] [--streams 1,4]
//                            [--out out/bench/daemon_bench.json]
// Without --model it uses a tube model (fast); the default model gives the production figures.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bench/bench_workload.h"
#include "core/body/synthesizer.h"
#include "core/camera/rig_io.h"
#include "core/capture/capture.h"
#include "core/databases/tube_model.h"
#include "core/fit/sequence_fitter.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/synth/motion.h"
#include "proto/model_io.h"
#include "proto/service_convert.h"
#include "scape/v1/fitting_service.grpc.pb.h"
#include "server/daemon.h"

namespace {

using scape::BodyParams;
using scape::CameraRig;
using scape::ScapeModel;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

struct Run {
  double seconds = 0;
  int64_t evaluations = 0;
};

Run InProcess(const scape::bench::Workload& w, const scape::SequenceFitOptions& options,
              int streams) {
  std::vector<int64_t> evaluations(streams, 0);
  // Fitters first (as the daemon's sessions are made before its clock starts).
  auto renderer =
      std::shared_ptr<scape::SilhouetteRenderer>(scape::CpuRasterizer::Create().value());
  std::vector<std::unique_ptr<scape::SequenceFitter>> fitters;
  for (int s = 0; s < streams; ++s)
    fitters.push_back(scape::SequenceFitter::Create(w.model, w.rig, renderer, options).value());
  std::vector<std::thread> threads;
  const auto t0 = Clock::now();
  for (int s = 0; s < streams; ++s)
    threads.emplace_back([&, s] {
      scape::SequenceFitter* fitter = fitters[s].get();
      for (size_t i = 0; i < w.masks.size(); ++i) {
        auto fit = fitter->FitFrame(static_cast<int>(i), i / 30.0, w.masks[i]);
        if (fit.ok()) evaluations[s] += fit->evaluations;
      }
    });
  for (std::thread& t : threads) t.join();
  Run r;
  r.seconds = Since(t0);
  for (int64_t e : evaluations) r.evaluations += e;
  return r;
}

Run ThroughDaemon(const scape::bench::Workload& w, const scape::v1::FitOptions& options,
                  int streams) {
  scape::server::ServerConfig c;
  c.listen_address = "127.0.0.1:0";
  c.worker_threads = streams;
  c.max_concurrent_fits = streams;
  c.log_level = "warn";
  auto server = scape::server::Daemon::Start(c, w.model).value();
  const std::string target = "127.0.0.1:" + std::to_string(server->port());
  std::vector<int64_t> evaluations(streams, 0);
  // Sessions first (set-up is not fitting), then all streams at once.
  std::vector<std::string> sessions;
  for (int s = 0; s < streams; ++s) {
    auto stub = scape::v1::ScapeFitter::NewStub(
        grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
    scape::v1::CreateSessionRequest request;
    scape::RigToProto(w.rig, request.mutable_rig());
    *request.mutable_options() = options;
    grpc::ClientContext context;
    scape::v1::Session session;
    if (!stub->CreateSession(&context, request, &session).ok()) std::abort();
    sessions.push_back(session.session_id());
  }
  std::vector<std::thread> threads;
  const auto t0 = Clock::now();
  for (int s = 0; s < streams; ++s)
    threads.emplace_back([&, s] {
      grpc::ChannelArguments args;
      args.SetInt("grpc.channel_id", s);  // a connection per stream, like separate clients
      auto stub = scape::v1::ScapeFitter::NewStub(
          grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args));
      grpc::ClientContext context;
      auto stream = stub->StreamFit(&context);
      std::thread writer([&] {
        for (size_t i = 0; i < w.frames.size(); ++i) {
          scape::v1::StreamFitRequest r;
          if (i == 0) r.set_session_id(sessions[s]);
          *r.mutable_frame() = w.frames[i];
          if (!stream->Write(r)) break;
        }
        stream->WritesDone();
      });
      scape::v1::StreamFitResponse response;
      while (stream->Read(&response)) evaluations[s] += response.result().evaluations();
      writer.join();
      if (!stream->Finish().ok()) std::abort();
    });
  for (std::thread& t : threads) t.join();
  Run r;
  r.seconds = Since(t0);
  for (int64_t e : evaluations) r.evaluations += e;
  server->Shutdown(10);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"daemon_bench: frames per second through scaped against in-process fitting"};
  std::string model_path, out = "out/bench/daemon_bench.json";
  int frames = 6, width = 0, height = 0, repeats = 3;
  std::vector<int> streams = {1, 4};
  uint32_t particles = 0, layers = 0, track_particles = 0, track_layers = 0;
  app.add_option("--model", model_path, "model file (default: a tube model)");
  app.add_option("--frames", frames, "frames per stream")->capture_default_str();
  app.add_option("--streams", streams, "concurrent streams to measure")->delimiter(',');
  app.add_option("--width", width, "image width (default 160 tube, 320 model)");
  app.add_option("--height", height, "image height (default 120 tube, 240 model)");
  app.add_option("--repeats", repeats, "runs of each side, the best kept")->capture_default_str();
  app.add_option("--particles", particles, "cold particles (default: the daemon's)");
  app.add_option("--layers", layers, "cold layers (default: the daemon's)");
  app.add_option("--track-particles", track_particles, "tracked particles");
  app.add_option("--track-layers", track_layers, "tracked layers");
  app.add_option("--out", out, "JSON file to write")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::warn);

  const bool tube = model_path.empty();
  auto loaded = scape::bench::LoadBenchModel(model_path);
  if (!loaded.ok()) {
    std::cerr << "daemon_bench: " << loaded.status().message() << "\n";
    return 2;
  }
  const std::shared_ptr<const ScapeModel> model = *loaded;
  if (width == 0) width = tube ? 160 : 320;
  if (height == 0) height = tube ? 120 : 240;
  const scape::bench::Workload w = scape::bench::MakeWorkload(model, frames, width, height, tube);

  // The daemon's defaults with one evaluating thread per frame, as both sides use them.
  scape::v1::FitOptions proto;
  proto.set_threads(1);
  if (particles) proto.mutable_cold()->set_particles(particles);
  if (layers) proto.mutable_cold()->set_layers(layers);
  if (track_particles) proto.mutable_track()->set_particles(track_particles);
  if (track_layers) proto.mutable_track()->set_layers(track_layers);
  const scape::SequenceFitOptions options =
      scape::FitOptionsFromProto(proto, scape::server::DefaultFitOptions(1), 1, model->NumBetas(),
                                 "options")
          .value();

  json results = json::array();
  for (int s : streams) {
    Run best_local, best_daemon;
    best_local.seconds = best_daemon.seconds = 1e30;
    for (int r = 0; r < repeats; ++r) {
      const Run local = InProcess(w, options, s);
      const Run daemon = ThroughDaemon(w, proto, s);
      if (local.seconds < best_local.seconds) best_local = local;
      if (daemon.seconds < best_daemon.seconds) best_daemon = daemon;
      std::cerr << "streams " << s << " run " << r << ": in-process " << local.seconds
                << " s, daemon " << daemon.seconds << " s\n";
    }
    const double n = static_cast<double>(s) * frames;
    const double local_fps = n / best_local.seconds, daemon_fps = n / best_daemon.seconds;
    results.push_back({{"streams", s},
                       {"frames", n},
                       {"in_process_fps", local_fps},
                       {"daemon_fps", daemon_fps},
                       {"overhead", 1.0 - daemon_fps / local_fps},
                       {"in_process_seconds", best_local.seconds},
                       {"daemon_seconds", best_daemon.seconds},
                       {"in_process_evaluations", best_local.evaluations},
                       {"daemon_evaluations", best_daemon.evaluations}});
  }
  json report = {{"benchmark", "daemon_bench"},
                 {"model", tube ? "tube 60x40, 3 parts, 3 betas" : model_path},
                 {"vertices", model->NumVertices()},
                 {"faces", model->NumFaces()},
                 {"cameras", w.rig.NumCameras()},
                 {"width", width},
                 {"height", height},
                 {"frames_per_stream", frames},
                 {"repeats", repeats},
                 {"cold", {options.cold.search.particles, options.cold.search.layers}},
                 {"track", {options.track.search.particles, options.track.search.layers}},
                 {"cores", std::thread::hardware_concurrency()},
                 {"results", results}};
  std::error_code ec;
  if (!std::filesystem::path(out).parent_path().empty())
    std::filesystem::create_directories(std::filesystem::path(out).parent_path(), ec);
  std::ofstream(out) << report.dump(2) << "\n";
  std::cout << report.dump(2) << "\n";
  return 0;
}
