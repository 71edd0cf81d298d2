// scaped as operators run it: several daemon processes on loopback, driven through scape-client's
// library as a studio's client would, the figures printed and written as JSON.
//
//   cluster_bench failover [--frames 40] [--fps 15]         3 daemons, 3 concurrent streams paced
//       at --fps; one daemon is SIGKILLed mid-stream: frames lost and answered twice (both must be
//       0), the added latency (the largest increase of a frame's latency over the same frame's in
//       a run without the kill) and the largest joint-angle difference from that run.
//   cluster_bench scaling [--replicas N] [--seconds 20]     1 daemon, then N daemons, each pinned
//       to a core of its own (sched_setaffinity, one fitting thread); as many streams as daemons,
//       unpaced: frames per second and scaling_ratio = fps(N) / (N · fps(1)).
//   cluster_bench take [--frames 200] [--replicas 3] [--overlap 8]   a long take: one stream on
//       one daemon, then FitTake's chunks on one daemon and over all of them: wall times, and the
//       joint distances from the single run and between chunks where they overlap.
//   cluster_bench soak [--streams 8] [--seconds 600]        one daemon, `streams` streams for
//       `seconds`, each a loop of sessions of --frames frames paced at --fps; resident memory
//       sampled every second (growth from the warm-up, the first fifth, to the last tenth), frame
//       latency percentiles, errors; then SIGTERM while the streams run: every frame the daemon
//       accepted must be answered, and it must exit 0.
// Common, before the mode: [--scaped PATH] [--model M.scape (default: a tube model)]
//         [--width W --height H] [--out DIR (out/bench)] (writes DIR/cluster_<mode>.json).

#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench/bench_workload.h"
#include "client/scape_client.h"
#include "core/camera/rig_io.h"
#include "proto/model_io.h"
#include "proto/service_convert.h"
#include "server/fitting_service.h"

#ifndef SCAPED_PATH
#error "SCAPED_PATH must name the scaped binary"
#endif

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace v1 = scape::v1;

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

struct Options {
  std::string scaped = SCAPED_PATH, model, out = "out/bench";
  int width = 0, height = 0, frames = 40, replicas = 0, streams = 8, overlap = 8;
  double fps = 15, seconds = 0;
};

// A scaped subprocess on a loopback port of its own, optionally pinned to one core.
class Daemon {
 public:
  Daemon(const Options& o, const std::string& model, const std::string& dir, int cpu,
         std::vector<std::string> extra) {
    fs::create_directories(dir);
    const std::string port_file = dir + "/port";
    fs::remove(port_file);
    std::vector<std::string> argv = {o.scaped,           "--model",     model,
                                     "--listen-address", "127.0.0.1:0", "--port-file",
                                     port_file,          "--log-level", "error"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    // Everything the child needs is made before fork: with other threads running (gRPC's), the
    // child may not allocate.
    std::vector<char*> a;
    for (std::string& s : argv) a.push_back(s.data());
    a.push_back(nullptr);
    cpu_set_t set;
    CPU_ZERO(&set);
    if (cpu >= 0) CPU_SET(cpu, &set);
    pid_ = fork();
    if (pid_ == 0) {
      if (cpu >= 0) sched_setaffinity(0, sizeof(set), &set);
      execv(a[0], a.data());
      _exit(127);
    }
    for (int i = 0; i < 600 && port_ == 0; ++i) {
      std::ifstream in(port_file);
      if (!(in >> port_)) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (port_ == 0) {
      std::cerr << "cluster_bench: scaped did not start\n";
      std::exit(1);
    }
  }
  ~Daemon() {
    if (!exited_) {
      kill(pid_, SIGKILL);
      Wait();
    }
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  pid_t pid() const { return pid_; }
  int Wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    exited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  // Resident memory, MiB (VmRSS of /proc/<pid>/status); 0 when it cannot be read.
  double RssMib() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    std::string key;
    while (in >> key) {
      if (key == "VmRSS:") {
        double kib = 0;
        in >> kib;
        return kib / 1024;
      }
      in.ignore(1 << 12, '\n');
    }
    return 0;
  }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  bool exited_ = false;
};

std::unique_ptr<scape::client::ScapeClient> ClientOf(const std::vector<Daemon*>& daemons) {
  scape::client::ClientOptions o;
  for (const Daemon* d : daemons) o.servers.push_back(d->address());
  o.retries = 3;
  o.retry_backoff_s = 0.05;
  return scape::client::ScapeClient::Create(o).value();
}

// Fast searches, one evaluating thread: the figures are about the daemons, not the search.
v1::FitOptions BenchFitOptions() {
  v1::FitOptions o;
  o.set_threads(1);
  o.mutable_cold()->set_particles(60);
  o.mutable_cold()->set_layers(6);
  return o;
}

// One stream of `count` frames (the workload's, cycled; indices 0..count−1) through the client,
// paced at `fps` (0: as fast as flow control lets them go). Per frame: the seconds from handing
// it to the client to its result.
struct StreamRecord {
  absl::Status status;
  std::vector<v1::FrameResult> results;
  std::vector<double> latency_s;
  Clock::time_point t0;               // when the stream began
  std::vector<double> answered_at_s;  // per result, seconds from t0
  scape::client::StreamStats stats;
};
StreamRecord Stream(scape::client::ScapeClient& c, const scape::bench::Workload& w, int64_t count,
                    double fps) {
  StreamRecord out;
  v1::Rig rig;
  scape::RigToProto(w.rig, &rig);
  std::vector<Clock::time_point> sent(count);
  const auto t0 = Clock::now();
  out.t0 = t0;
  auto stats = c.StreamSequence(
      rig, BenchFitOptions(), v1::BodyParams(), count,
      [&](int64_t i) -> absl::StatusOr<v1::Frame> {
        if (fps > 0)
          std::this_thread::sleep_until(t0 + std::chrono::duration_cast<Clock::duration>(
                                                 std::chrono::duration<double>(i / fps)));
        // A resent frame keeps its first send time: its latency includes the failover.
        if (sent[i] == Clock::time_point()) sent[i] = Clock::now();
        v1::Frame f = w.frames[i % w.frames.size()];
        f.set_index(i);
        f.set_timestamp_s(i / 30.0);
        return f;
      },
      [&](const v1::FrameResult& r) {
        out.latency_s.push_back(
            std::chrono::duration<double>(Clock::now() - sent[r.index()]).count());
        out.answered_at_s.push_back(Since(t0));
        out.results.push_back(r);
      });
  out.status = stats.status();
  if (stats.ok()) out.stats = *stats;
  return out;
}

std::string TempModel(const Options& o, const scape::ScapeModel& model, const std::string& dir) {
  if (!o.model.empty()) return o.model;
  fs::create_directories(dir);
  const std::string path = dir + "/tube.scape";
  if (!scape::SaveModel(model, path).ok()) std::exit(1);
  return path;
}

json Failover(const Options& o, const scape::bench::Workload& w, const std::string& model,
              const std::string& dir) {
  Daemon a(o, model, dir + "/a", -1, {"--worker-threads", "1"});
  Daemon b(o, model, dir + "/b", -1, {"--worker-threads", "1"});
  Daemon d(o, model, dir + "/d", -1, {"--worker-threads", "1"});
  auto c = ClientOf({&a, &b, &d});
  const auto three = [&](const std::function<void()>& during) {
    std::vector<StreamRecord> runs(3);
    std::vector<std::thread> threads;
    for (int k = 0; k < 3; ++k)
      threads.emplace_back([&, k] { runs[k] = Stream(*c, w, o.frames, o.fps); });
    during();
    for (std::thread& t : threads) t.join();
    return runs;
  };
  const std::vector<StreamRecord> reference = three([] {});
  const int64_t before = c->GetMetrics(1).value().frames_fitted();
  // b holds one of the three streams (round robin); it is killed once it has fitted a third.
  std::atomic<bool> killed{false}, done{false};
  std::thread killer([&] {
    while (!done) {
      auto m = c->GetMetrics(1);
      if (m.ok() && m->frames_fitted() >= before + o.frames / 3) {
        kill(b.pid(), SIGKILL);
        killed = true;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  const std::vector<StreamRecord> run = three([] {});
  done = true;
  killer.join();
  int64_t lost = 0, twice = 0, moved = -1;
  double max_angle = 0;
  for (int k = 0; k < 3; ++k) {
    if (!run[k].status.ok() || !reference[k].status.ok()) {
      std::cerr << "cluster_bench: stream " << k << ": " << run[k].status << " "
                << reference[k].status << "\n";
      std::exit(1);
    }
    std::vector<int> seen(o.frames, 0);
    for (const v1::FrameResult& r : run[k].results) ++seen[r.index()];
    for (int n : seen) {
      lost += n == 0;
      twice += n > 1;
    }
    if (run[k].stats.resumes > 0) moved = k;
    for (size_t i = 0; i < run[k].results.size() && i < reference[k].results.size(); ++i) {
      const auto& got = run[k].results[i].params().body_pose();
      const auto& want = reference[k].results[i].params().body_pose();
      for (int j = 0; j < std::min(got.size(), want.size()); ++j)
        max_angle = std::max(max_angle, std::abs(got[j] - want[j]));
    }
  }
  std::vector<double> all_reference;
  for (const StreamRecord& r : reference)
    all_reference.insert(all_reference.end(), r.latency_s.begin(), r.latency_s.end());
  // Added latency: the largest increase of one frame's latency over the same frame's without the
  // kill (the frames resent after it waited for the failover), and the two runs' worst.
  double added = 0, worst_moved = 0, worst_reference = 0;
  if (moved >= 0) {
    const std::vector<double>&a = run[moved].latency_s, &r = reference[moved].latency_s;
    for (size_t i = 0; i < a.size() && i < r.size(); ++i) added = std::max(added, a[i] - r[i]);
    worst_moved = *std::max_element(a.begin(), a.end());
    worst_reference = *std::max_element(r.begin(), r.end());
  }
  return {{"benchmark", "cluster_failover"},
          {"daemons", 3},
          {"streams", 3},
          {"frames_per_stream", o.frames},
          {"fps", o.fps},
          {"killed", killed.load()},
          {"streams_moved", moved >= 0 ? 1 : 0},
          {"failover_frames_lost", lost},
          {"failover_frames_answered_twice", twice},
          {"failover_added_latency_s", added},
          {"failover_worst_latency_s", worst_moved},
          {"reference_worst_latency_s", worst_reference},
          {"reference_latency_p50_s", Quantile(all_reference, 0.5)},
          {"failover_max_joint_angle_difference_rad", max_angle}};
}

json Scaling(const Options& o, const scape::bench::Workload& w, const std::string& model,
             const std::string& dir) {
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int n = o.replicas > 0 ? o.replicas : cores;
  const double seconds = o.seconds > 0 ? o.seconds : 20;
  const auto measure = [&](int replicas) {
    std::vector<std::unique_ptr<Daemon>> daemons;
    std::vector<Daemon*> raw;
    for (int i = 0; i < replicas; ++i) {
      daemons.push_back(
          std::make_unique<Daemon>(o, model, dir + "/r" + std::to_string(i), i % cores,
                                   std::vector<std::string>{"--worker-threads", "1"}));
      raw.push_back(daemons.back().get());
    }
    auto c = ClientOf(raw);
    // Streams long enough to outlast `seconds`; frames answered before the deadline count.
    std::atomic<int64_t> frames{0};
    std::atomic<bool> stop{false};
    const auto t0 = Clock::now();
    std::vector<std::thread> threads;
    for (int s = 0; s < replicas; ++s)
      threads.emplace_back([&] {
        while (!stop) {
          StreamRecord r = Stream(*c, w, static_cast<int64_t>(w.frames.size()), 0);
          if (!r.status.ok()) {
            std::cerr << "cluster_bench: " << r.status << "\n";
            std::exit(1);
          }
          // Frames answered before the deadline count, by when each was answered.
          for (const double at : r.answered_at_s)
            if (std::chrono::duration<double>(r.t0 - t0).count() + at < seconds) ++frames;
          if (Since(t0) >= seconds) stop = true;
        }
      });
    for (std::thread& t : threads) t.join();
    return static_cast<double>(frames.load()) / seconds;
  };
  const double one = measure(1);
  const double many = measure(n);
  const double ratio = many / (n * one);
  return {{"benchmark", "cluster_scaling"},
          {"replicas", n},
          {"cores", cores},
          {"pinned", "each daemon to core (i mod cores) by sched_setaffinity, 1 fitting thread"},
          {"seconds", seconds},
          {"fps_1", one},
          {"fps_n", many},
          {"scaling_ratio", ratio}};
}

// Joint positions of a result, metres (name order as the result gives them).
std::vector<Eigen::Vector3d> JointsOf(const v1::FrameResult& r) {
  std::vector<Eigen::Vector3d> out;
  for (const v1::NamedPoint& p : r.joints()) out.emplace_back(p.x(), p.y(), p.z());
  return out;
}

json Take(const Options& o, const scape::bench::Workload& w, const std::string& model,
          const std::string& dir) {
  const int n = o.replicas > 0 ? o.replicas : 3;
  std::vector<std::unique_ptr<Daemon>> daemons;
  std::vector<Daemon*> raw;
  for (int i = 0; i < n; ++i) {
    daemons.push_back(std::make_unique<Daemon>(o, model, dir + "/t" + std::to_string(i), -1,
                                               std::vector<std::string>{"--worker-threads", "1"}));
    raw.push_back(daemons.back().get());
  }
  v1::Rig rig;
  scape::RigToProto(w.rig, &rig);
  const int64_t count = static_cast<int64_t>(w.frames.size());
  const scape::client::FrameSource source = [&](int64_t i) -> absl::StatusOr<v1::Frame> {
    return w.frames[i];
  };
  // The single run: one stream on one daemon.
  auto one = ClientOf({raw[0]});
  std::vector<v1::FrameResult> single;
  auto t0 = Clock::now();
  auto s = one->StreamSequence(rig, BenchFitOptions(), v1::BodyParams(), count, source,
                               [&](const v1::FrameResult& r) { single.push_back(r); });
  const double single_seconds = Since(t0);
  if (!s.ok()) {
    std::cerr << "cluster_bench: " << s.status() << "\n";
    std::exit(1);
  }
  // The take in chunks: on the first daemon alone, then over all of them.
  const auto chunked = [&](const std::vector<Daemon*>& on, double* seconds,
                           scape::client::TakeStats* stats) {
    auto c = ClientOf(on);
    std::vector<v1::FrameResult> got;
    scape::client::TakeOptions take;
    take.chunks = n;
    take.overlap = o.overlap;
    const auto t = Clock::now();
    auto r = c->FitTake(
        rig, BenchFitOptions(), v1::BodyParams(), count, source,
        [&](const v1::FrameResult& f) { got.push_back(f); }, take);
    *seconds = Since(t);
    if (!r.ok()) {
      std::cerr << "cluster_bench: " << r.status() << "\n";
      std::exit(1);
    }
    *stats = *r;
    return got;
  };
  double seconds_1 = 0, seconds_n = 0;
  scape::client::TakeStats stats_1, stats_n;
  const std::vector<v1::FrameResult> on_one = chunked({raw[0]}, &seconds_1, &stats_1);
  const std::vector<v1::FrameResult> on_all = chunked(raw, &seconds_n, &stats_n);
  // Against the single run: joint distances, metres.
  double max_joint = 0, sum_joint = 0;
  int64_t joints = 0;
  for (size_t f = 0; f < single.size() && f < on_all.size(); ++f) {
    const auto a = JointsOf(single[f]), b = JointsOf(on_all[f]);
    for (size_t j = 0; j < std::min(a.size(), b.size()); ++j) {
      const double d = (a[j] - b[j]).norm();
      max_joint = std::max(max_joint, d);
      sum_joint += d;
      ++joints;
    }
  }
  return {{"benchmark", "cluster_take"},
          {"frames", count},
          {"replicas", n},
          {"chunks", stats_n.chunks},
          {"overlap", o.overlap},
          {"single_stream_seconds", single_seconds},
          {"chunked_1_replica_seconds", seconds_1},
          {"chunked_n_replicas_seconds", seconds_n},
          {"speedup_n_over_single", single_seconds / seconds_n},
          {"mean_joint_difference_from_single_mm", joints > 0 ? 1000 * sum_joint / joints : 0},
          {"max_joint_difference_from_single_mm", 1000 * max_joint},
          {"overlap_max_joint_distance_mm",
           1000 * (stats_n.overlap_max_joint_m.empty()
                       ? 0
                       : *std::max_element(stats_n.overlap_max_joint_m.begin(),
                                           stats_n.overlap_max_joint_m.end()))},
          {"overlap_max_joint_angle_rad",
           stats_n.overlap_max_angle_rad.empty()
               ? 0
               : *std::max_element(stats_n.overlap_max_angle_rad.begin(),
                                   stats_n.overlap_max_angle_rad.end())}};
}

json Soak(const Options& o, const scape::bench::Workload& w, const std::string& model,
          const std::string& dir) {
  const double seconds = o.seconds > 0 ? o.seconds : 600;
  const int cores = static_cast<int>(std::thread::hardware_concurrency());
  Daemon d(o, model, dir + "/soak", -1,
           {"--worker-threads", std::to_string(cores), "--max-concurrent-fits",
            std::to_string(o.streams + 1), "--shutdown-grace", "30"});
  auto c = ClientOf({&d});
  v1::Rig rig;
  scape::RigToProto(w.rig, &rig);
  std::mutex mu;
  std::vector<double> latency;
  int64_t frames = 0, errors = 0;
  std::vector<std::pair<double, double>> rss;  // (seconds, MiB)
  std::atomic<bool> stop{false};
  const auto t0 = Clock::now();
  std::vector<std::thread> threads;
  for (int s = 0; s < o.streams; ++s)
    threads.emplace_back([&] {
      while (!stop) {
        StreamRecord r = Stream(*c, w, o.frames, o.fps);
        std::lock_guard<std::mutex> lock(mu);
        if (!r.status.ok()) {
          ++errors;
          std::cerr << "cluster_bench: soak stream: " << r.status << "\n";
        }
        for (const v1::FrameResult& f : r.results) errors += f.has_error();
        frames += static_cast<int64_t>(r.results.size());
        latency.insert(latency.end(), r.latency_s.begin(), r.latency_s.end());
      }
    });
  while (Since(t0) < seconds) {
    std::this_thread::sleep_for(std::chrono::seconds(1));
    rss.emplace_back(Since(t0), d.RssMib());
  }
  stop = true;
  for (std::thread& t : threads) t.join();
  const auto mean_rss = [&](double from, double to) {
    double sum = 0;
    int n = 0;
    for (const auto& [t, m] : rss)
      if (t >= from * seconds && t <= to * seconds) sum += m, ++n;
    return n > 0 ? sum / n : 0.0;
  };
  const double warm = mean_rss(0.1, 0.2), end = mean_rss(0.9, 1.0);

  // The drain: streams of raw StreamFit calls (no client resumption), SIGTERM once each has a
  // result; every frame the daemon accepted (its trailing metadata) must have been answered.
  std::atomic<int> started{0};
  std::vector<int64_t> accepted(o.streams, -1), answered(o.streams, 0);
  std::vector<std::thread> drains;
  for (int s = 0; s < o.streams; ++s)
    drains.emplace_back([&, s] {
      auto stub = v1::ScapeFitter::NewStub(
          grpc::CreateChannel(d.address(), grpc::InsecureChannelCredentials()));
      v1::CreateSessionRequest create;
      *create.mutable_rig() = rig;
      *create.mutable_options() = BenchFitOptions();
      v1::Session session;
      {
        grpc::ClientContext cc;
        if (!stub->CreateSession(&cc, create, &session).ok()) return;
      }
      grpc::ClientContext context;
      auto stream = stub->StreamFit(&context);
      std::thread writer([&] {
        for (int i = 0; i < 100000; ++i) {
          v1::StreamFitRequest r;
          if (i == 0) r.set_session_id(session.session_id());
          *r.mutable_frame() = w.frames[i % w.frames.size()];
          r.mutable_frame()->set_index(i);
          if (!stream->Write(r)) break;
          std::this_thread::sleep_for(std::chrono::duration<double>(1 / std::max(o.fps, 1.0)));
        }
        stream->WritesDone();
      });
      v1::StreamFitResponse response;
      while (stream->Read(&response)) {
        if (++answered[s] == 1) ++started;
      }
      writer.join();
      stream->Finish();
      const auto& md = context.GetServerTrailingMetadata();
      const auto it = md.find(scape::server::kFramesAcceptedKey);
      if (it != md.end())
        accepted[s] = std::stoll(std::string(it->second.data(), it->second.size()));
    });
  for (int i = 0; i < 6000 && started < o.streams; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  kill(d.pid(), SIGTERM);
  for (std::thread& t : drains) t.join();
  const int exit_code = d.Wait();
  int64_t drain_accepted = 0, drain_answered = 0, drain_lost = 0;
  for (int s = 0; s < o.streams; ++s) {
    drain_accepted += std::max<int64_t>(accepted[s], 0);
    drain_answered += answered[s];
    drain_lost += accepted[s] < 0 ? answered[s] : std::max<int64_t>(0, accepted[s] - answered[s]);
  }
  json samples = json::array();
  for (const auto& [t, m] : rss) samples.push_back({t, m});
  return {{"benchmark", "cluster_soak"},
          {"streams", o.streams},
          {"soak_seconds", seconds},
          {"fps_per_stream", o.fps},
          {"frames", frames},
          {"errors", errors},
          {"rss_warm_mib", warm},
          {"rss_end_mib", end},
          {"rss_growth_percent", warm > 0 ? 100 * (end - warm) / warm : 0},
          {"latency_p50_ms", 1000 * Quantile(latency, 0.5)},
          {"latency_p99_ms", 1000 * Quantile(latency, 0.99)},
          {"drain_frames_accepted", drain_accepted},
          {"drain_frames_answered", drain_answered},
          {"drain_frames_lost", drain_lost},
          {"daemon_exit_code", exit_code},
          {"rss_samples", samples}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cluster_bench: scaped daemons on loopback through scape-client"};
  Options o;
  app.add_option("--scaped", o.scaped, "scaped binary")->capture_default_str();
  app.add_option("--model", o.model, "model file (default: a tube model)");
  app.add_option("--width", o.width, "image width (default 160 tube, 320 model)");
  app.add_option("--height", o.height, "image height (default 120 tube, 240 model)");
  app.add_option("--out", o.out, "folder of the JSON file")->capture_default_str();
  app.require_subcommand(1);
  CLI::App* failover = app.add_subcommand("failover", "SIGKILL of one of 3 daemons mid-stream");
  failover->add_option("--frames", o.frames, "frames per stream")->capture_default_str();
  failover->add_option("--fps", o.fps, "frames per second each stream sends")
      ->capture_default_str();
  CLI::App* scaling = app.add_subcommand("scaling", "frames per second of 1 and N pinned daemons");
  scaling->add_option("--replicas", o.replicas, "N (default: the cores)");
  scaling->add_option("--seconds", o.seconds, "measured seconds per configuration (20)");
  CLI::App* take = app.add_subcommand("take", "a long take in chunks over N daemons");
  take->add_option("--frames", o.frames, "frames of the take (200)");
  take->add_option("--replicas", o.replicas, "N (default 3)");
  take->add_option("--overlap", o.overlap, "frames each chunk fits again")->capture_default_str();
  CLI::App* soak = app.add_subcommand("soak", "streams against one daemon, then SIGTERM");
  soak->add_option("--streams", o.streams, "concurrent streams")->capture_default_str();
  soak->add_option("--seconds", o.seconds, "seconds (600)");
  soak->add_option("--frames", o.frames, "frames per session")->capture_default_str();
  soak->add_option("--fps", o.fps, "frames per second each stream sends")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::warn);
  signal(SIGPIPE, SIG_IGN);

  auto model = scape::bench::LoadBenchModel(o.model);
  if (!model.ok()) {
    std::cerr << "cluster_bench: " << model.status().message() << "\n";
    return 2;
  }
  const bool tube = o.model.empty();
  const int width = o.width > 0 ? o.width : (tube ? 160 : 320);
  const int height = o.height > 0 ? o.height : (tube ? 120 : 240);
  if (*take && o.frames == 40) o.frames = 200;
  // The take is one long motion; the other modes cycle 30 frames.
  const scape::bench::Workload w =
      scape::bench::MakeWorkload(*model, *take ? o.frames : 30, width, height, tube);
  const std::string dir =
      (fs::temp_directory_path() / ("cluster_bench_" + std::to_string(getpid()))).string();
  const std::string model_path = TempModel(o, **model, dir);
  json report;
  std::string mode;
  if (*failover) report = Failover(o, w, model_path, dir), mode = "failover";
  if (*scaling) report = Scaling(o, w, model_path, dir), mode = "scaling";
  if (*soak) report = Soak(o, w, model_path, dir), mode = "soak";
  if (*take) report = Take(o, w, model_path, dir), mode = "take";
  report["model"] = tube ? "tube 60x40, 3 parts, 3 betas" : o.model;
  report["width"] = width;
  report["height"] = height;
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(o.out);
  const std::string path = o.out + "/cluster_" + mode + ".json";
  std::ofstream(path) << report.dump(2) << "\n";
  json shown = report;
  shown.erase("rss_samples");
  std::cout << shown.dump(2) << "\n";
  std::cerr << "cluster_bench: wrote " << path << "\n";
  return 0;
}
