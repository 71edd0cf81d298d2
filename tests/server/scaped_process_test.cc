// The `scaped` binary as a subprocess: flags and config file, the port file, SIGTERM during a
// stream (no accepted frame's result is lost, the process exits 0), and the client library's round
// robin and stream resumption across daemons when one of them shuts down or is killed.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/scape_client.h"
#include "proto/model_io.h"
#include "tests/server/daemon_fixture.h"

#ifndef SCAPED_PATH
#error "SCAPED_PATH must name the scaped binary"
#endif

namespace scape::testing {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// An idle gRPC client reads its sockets only on its backup poller (every 5 s by default), so a
// daemon's graceful GOAWAY to this test's idle channels would wait that long: poll faster.
const bool kFastBackupPoll = [] {
  setenv("GRPC_CLIENT_CHANNEL_BACKUP_POLL_INTERVAL_MS", "50", 1);
  return true;
}();

// A scaped subprocess on an ephemeral port.
class Daemon {
 public:
  explicit Daemon(std::vector<std::string> args) {
    dir_ = fs::path(::testing::TempDir()) /
           ("scaped_" + std::to_string(getpid()) + "_" + std::to_string(counter_++));
    fs::create_directories(dir_);
    model_ = (dir_ / "tube.scape").string();
    EXPECT_TRUE(SaveModel(*TubeModelForServer(), model_).ok());
    const std::string port_file = (dir_ / "port").string();
    std::vector<std::string> argv = {SCAPED_PATH,   "--model",     model_,   "--listen-address",
                                     "127.0.0.1:0", "--port-file", port_file};
    if (std::find(args.begin(), args.end(), "--log-level") == args.end())
      args.insert(args.end(), {"--log-level", "warn"});
    argv.insert(argv.end(), args.begin(), args.end());
    pid_ = fork();
    if (pid_ == 0) {
      std::vector<char*> a;
      for (std::string& s : argv) a.push_back(s.data());
      a.push_back(nullptr);
      execv(a[0], a.data());
      _exit(127);
    }
    Eventually(
        [&] {
          std::ifstream in(port_file);
          return bool(in >> port_);
        },
        60);
  }
  ~Daemon() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  // Exit status after a signal (waits).
  int Stop(int signal_number) {
    kill(pid_, signal_number);
    return Wait();
  }
  int Wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    exited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  const fs::path& dir() const { return dir_; }

 private:
  static inline int counter_ = 0;
  fs::path dir_;
  std::string model_;
  pid_t pid_ = -1;
  int port_ = 0;
  bool exited_ = false;
};

TEST(ScapedProcess, StartsFromFlagsAndAConfigFileAndRejectsBadOptions) {
  const fs::path dir =
      fs::path(::testing::TempDir()) / ("scaped_config_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string config = (dir / "scaped.toml").string();
  std::ofstream(config) << "max-sessions = 3\nstream-queue-frames = 2\nworker-threads = 1\n";
  Daemon d({"--config", config, "--max-concurrent-fits", "2"});
  ASSERT_GT(d.port(), 0);
  auto stub = Stub(d.port());
  grpc::ClientContext context;
  v1::ModelInfo info;
  ASSERT_TRUE(stub->GetModelInfo(&context, {}, &info).ok());
  EXPECT_EQ(info.limits().max_sessions(), 3u);
  EXPECT_EQ(info.limits().stream_queue_frames(), 2u);
  EXPECT_EQ(info.limits().max_concurrent_fits(), 2u);
  EXPECT_EQ(d.Stop(SIGINT), 0);

  const std::string bad = std::string(SCAPED_PATH) + " --max-sessions 0 2> /dev/null";
  EXPECT_EQ(WEXITSTATUS(std::system(bad.c_str())), 2);
  const std::string missing =
      std::string(SCAPED_PATH) +
      " --model /nonexistent.scape --listen-address 127.0.0.1:0 2> /dev/null";
  EXPECT_EQ(WEXITSTATUS(std::system(missing.c_str())), 2);
}

TEST(ScapedProcess, SigtermDuringAStreamLosesNoAcceptedFrame) {
  Daemon d({"--worker-threads", "1", "--shutdown-grace", "60"});
  ASSERT_GT(d.port(), 0);
  auto stub = Stub(d.port());
  const CameraRig rig = SmallRing();
  v1::FitOptions o = FastOptions();
  o.mutable_track()->set_particles(60);
  o.mutable_track()->set_layers(6);
  grpc::ClientContext cc;
  v1::Session session;
  ASSERT_TRUE(stub->CreateSession(&cc, SessionRequest(rig, o), &session).ok());
  const std::vector<v1::Frame> frames = MakeFrames(10, rig);
  grpc::ClientContext context;
  auto stream = stub->StreamFit(&context);
  std::thread writer([&] {
    for (size_t i = 0; i < frames.size(); ++i) {
      v1::StreamFitRequest r;
      if (i == 0) r.set_session_id(session.session_id());
      *r.mutable_frame() = frames[i];
      if (!stream->Write(r)) return;
      // Frames keep coming after the signal.
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    stream->WritesDone();
  });
  std::vector<int64_t> indices;
  v1::StreamFitResponse response;
  while (stream->Read(&response)) {
    indices.push_back(response.result().index());
    EXPECT_FALSE(response.result().has_error());
    if (indices.size() == 1) kill(d.pid(), SIGTERM);
  }
  writer.join();
  const grpc::Status status = stream->Finish();
  EXPECT_TRUE(status.ok() || status.error_code() == grpc::StatusCode::UNAVAILABLE)
      << status.error_message();
  const auto& md = context.GetServerTrailingMetadata();
  const auto it = md.find(server::kFramesAcceptedKey);
  ASSERT_NE(it, md.end());
  const int64_t accepted = std::stoll(std::string(it->second.data(), it->second.size()));
  EXPECT_EQ(static_cast<int64_t>(indices.size()), accepted);
  for (size_t i = 0; i < indices.size(); ++i) EXPECT_EQ(indices[i], static_cast<int64_t>(i));
  if (!status.ok()) {
    EXPECT_THAT(status.error_message(), HasSubstr("shutting down"));
  }
  EXPECT_EQ(d.Wait(), 0);
}

TEST(ScapedProcess, TheClientResumesAStreamOnAnotherDaemonWhenOneShutsDown) {
  Daemon a({"--worker-threads", "1"});
  Daemon b({"--worker-threads", "1"});
  ASSERT_GT(a.port(), 0);
  ASSERT_GT(b.port(), 0);
  client::ClientOptions options;
  options.servers = {"127.0.0.1:" + std::to_string(a.port()),
                     "127.0.0.1:" + std::to_string(b.port())};
  options.retries = 3;
  options.retry_backoff_s = 0.05;
  auto c = client::ScapeClient::Create(options).value();
  // Round robin: GetModelInfo answers from both.
  ASSERT_TRUE(c->GetModelInfo(false).ok());
  ASSERT_TRUE(c->GetModelInfo(false).ok());

  const CameraRig rig = SmallRing();
  v1::Rig r;
  RigToProto(rig, &r);
  const std::vector<v1::Frame> frames = MakeFrames(8, rig);
  std::vector<int64_t> indices;
  bool stopped = false;
  auto stats = c->StreamSequence(
      r, FastOptions(), v1::BodyParams(), static_cast<int64_t>(frames.size()),
      [&](int64_t i) -> absl::StatusOr<v1::Frame> {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        return frames[i];
      },
      [&](const v1::FrameResult& result) {
        indices.push_back(result.index());
        if (!stopped) {
          stopped = true;
          // Stop whichever daemon took the stream (the first the round robin picks next: a).
          kill(a.pid(), SIGTERM);
        }
      });
  ASSERT_TRUE(stats.ok()) << stats.status();
  ASSERT_EQ(indices.size(), frames.size());
  for (size_t i = 0; i < indices.size(); ++i) EXPECT_EQ(indices[i], static_cast<int64_t>(i));
  EXPECT_EQ(a.Wait(), 0);
  // The round robin gave the stream to a (third pick); when a stopped before it had accepted every
  // frame, the rest went to b.
  EXPECT_EQ(stats->servers.front(), options.servers[0]);
  if (stats->resumes > 0) {
    EXPECT_EQ(stats->servers.back(), options.servers[1]);
  }
}

TEST(ScapedProcess, ServerNamesResolveToEveryAddressAndBadOnesAreNamed) {
  auto ip = client::ResolveServers({"127.0.0.1:7", "[::1]:8", "127.0.0.1:7"});
  ASSERT_TRUE(ip.ok()) << ip.status();
  ASSERT_EQ(ip->size(), 2u);  // the duplicate dropped
  EXPECT_EQ((*ip)[0].address, "127.0.0.1:7");
  EXPECT_EQ((*ip)[1].address, "[::1]:8");
  auto named = client::ResolveServers({"localhost:9"});
  ASSERT_TRUE(named.ok()) << named.status();
  ASSERT_FALSE(named->empty());
  bool loopback = false;
  for (const client::ResolvedServer& r : *named) {
    EXPECT_EQ(r.name, "localhost:9");
    loopback |= r.address == "127.0.0.1:9" || r.address == "[::1]:9";
  }
  EXPECT_TRUE(loopback);
  for (const std::string bad : {"no-port", "host:", ":5", "::1:5", "host:x1"}) {
    auto r = client::ResolveServers({bad});
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_THAT(r.status().message(), HasSubstr(bad)) << r.status();
  }
  auto unknown = client::ResolveServers({"no-such-host.invalid:5"});
  ASSERT_FALSE(unknown.ok());
  EXPECT_THAT(unknown.status().message(), HasSubstr("cannot resolve \"no-such-host.invalid\""));
}

// Three streams through one client over three daemons, each stream's frames paced so that the
// streams are still running when `on_results` (called with every stream's result count, under a
// lock) acts. Returns each stream's results and stats.
struct StreamRun {
  std::vector<std::vector<v1::FrameResult>> results;
  std::vector<absl::StatusOr<client::StreamStats>> stats;
  std::vector<std::vector<double>> arrival_s;  // seconds from the start of each result
};
StreamRun RunThreeStreams(client::ScapeClient& c, const std::vector<v1::Frame>& frames,
                          const std::function<void(const std::vector<int>&)>& on_results) {
  const CameraRig rig = SmallRing();
  v1::Rig r;
  RigToProto(rig, &r);
  StreamRun run;
  run.results.resize(3);
  run.arrival_s.resize(3);
  run.stats.assign(3, absl::UnknownError("not run"));
  std::mutex mu;
  std::vector<int> counts(3, 0);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::thread> threads;
  for (int k = 0; k < 3; ++k)
    threads.emplace_back([&, k] {
      run.stats[k] = c.StreamSequence(
          r, FastOptions(), v1::BodyParams(), static_cast<int64_t>(frames.size()),
          [&](int64_t i) -> absl::StatusOr<v1::Frame> {
            std::this_thread::sleep_for(std::chrono::milliseconds(30));
            return frames[i];
          },
          [&](const v1::FrameResult& result) {
            std::lock_guard<std::mutex> lock(mu);
            run.results[k].push_back(result);
            run.arrival_s[k].push_back(
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
            ++counts[k];
            on_results(counts);
          });
    });
  for (std::thread& t : threads) t.join();
  return run;
}

TEST(ScapedProcess, SigkillOfOneOfThreeDaemonsLosesNoFrameOfThreeStreams) {
  Daemon a({"--worker-threads", "1"});
  Daemon b({"--worker-threads", "1"});
  Daemon d({"--worker-threads", "1"});
  ASSERT_GT(a.port(), 0);
  ASSERT_GT(b.port(), 0);
  ASSERT_GT(d.port(), 0);
  client::ClientOptions options;
  options.servers = {"127.0.0.1:" + std::to_string(a.port()),
                     "127.0.0.1:" + std::to_string(b.port()),
                     "127.0.0.1:" + std::to_string(d.port())};
  options.retries = 3;
  options.retry_backoff_s = 0.05;
  auto c = client::ScapeClient::Create(options).value();
  const std::vector<v1::Frame> frames = MakeFrames(12, SmallRing());

  // Without a kill: the reference every stream's results must match.
  const StreamRun reference = RunThreeStreams(*c, frames, [](const std::vector<int>&) {});
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(reference.stats[k].ok()) << reference.stats[k].status();
    ASSERT_EQ(reference.results[k].size(), frames.size());
  }
  // Round robin puts the three streams on the three daemons; b is killed (SIGKILL: no drain, the
  // frames it had accepted are lost with it) once it has fitted three frames of its stream.
  const int64_t before_run = c->GetMetrics(1).value().frames_fitted();
  std::atomic<bool> killed{false}, done{false};
  double killed_at_s = 0;
  const auto t0 = std::chrono::steady_clock::now();
  std::thread killer([&] {
    while (!done) {
      absl::StatusOr<v1::Metrics> m = c->GetMetrics(1);
      if (m.ok() && m->frames_fitted() >= before_run + 3) {
        killed_at_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        kill(b.pid(), SIGKILL);
        killed = true;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  const StreamRun run = RunThreeStreams(*c, frames, [](const std::vector<int>&) {});
  done = true;
  killer.join();
  ASSERT_TRUE(killed);
  EXPECT_EQ(b.Wait(), 128 + SIGKILL);
  int moved = 0;
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(run.stats[k].ok()) << "stream " << k << ": " << run.stats[k].status();
    // Every frame answered exactly once, in order, and without an error.
    ASSERT_EQ(run.results[k].size(), frames.size()) << "stream " << k;
    for (size_t i = 0; i < frames.size(); ++i) {
      const v1::FrameResult& got = run.results[k][i];
      EXPECT_EQ(got.index(), static_cast<int64_t>(i)) << "stream " << k;
      EXPECT_FALSE(got.has_error())
          << "stream " << k << " frame " << i << ": " << got.error().message();
      // The same bodies as without the kill: the moved stream carried on the same track.
      const v1::BodyParams& want = reference.results[k][i].params();
      ASSERT_EQ(got.params().body_pose_size(), want.body_pose_size());
      for (int j = 0; j < want.body_pose_size(); ++j)
        EXPECT_NEAR(got.params().body_pose(j), want.body_pose(j), 1e-6)
            << "stream " << k << " frame " << i << " dof " << j;
      for (int j = 0; j < want.transl_size(); ++j)
        EXPECT_NEAR(got.params().transl(j), want.transl(j), 1e-6);
      for (int j = 0; j < want.betas_size(); ++j)
        EXPECT_NEAR(got.params().betas(j), want.betas(j), 1e-6);
    }
    if (run.stats[k]->resumes > 0) {
      ++moved;
      EXPECT_EQ(run.stats[k]->servers.front(), options.servers[1]);
      EXPECT_NE(run.stats[k]->servers.back(), options.servers[1]);
      // The added latency: the longest wait for a result after the kill against without it.
      double worst = 0, worst_reference = 0;
      for (size_t i = 1; i < frames.size(); ++i) {
        worst = std::max(worst, run.arrival_s[k][i] - run.arrival_s[k][i - 1]);
        worst_reference =
            std::max(worst_reference, reference.arrival_s[k][i] - reference.arrival_s[k][i - 1]);
      }
      std::printf(
          "failover: the stream on the killed daemon moved after %.3f s; longest wait "
          "for a result %.3f s (%.3f s without the kill)\n",
          killed_at_s, worst, worst_reference);
    }
  }
  // Exactly the stream on b moved.
  EXPECT_EQ(moved, 1);
}

}  // namespace
}  // namespace scape::testing
