#pragma once

// A small synthetic world for the daemon's tests: a tube model (built once per test binary), a
// four-camera ring at 80×60, a short motion and its silhouettes as PNG bytes, an in-process
// scaped on an ephemeral loopback port and stubs to talk to it.

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "client/raw_unary.h"
#include "core/body/synthesizer.h"
#include "core/camera/rig_io.h"
#include "core/databases/tube_model.h"
#include "core/raster/cpu_rasterizer.h"
#include "proto/service_convert.h"
#include "scape/v1/fitting_service.grpc.pb.h"
#include "server/daemon.h"
#include "server/fitting_service.h"

namespace scape::testing {

inline std::shared_ptr<const ScapeModel> TubeModelForServer() {
  static const std::shared_ptr<const ScapeModel> model = [] {
    TubeModelOptions o;
    o.rings = 30;
    o.segments = 20;
    o.parts = 3;
    o.betas = 3;
    return std::make_shared<const ScapeModel>(MakeTubeModel(o).value());
  }();
  return model;
}

inline CameraRig SmallRing() {
  return MakeRingRig(4, 3.0, 1.0, Eigen::Vector3d(0, 0, 0.5), 80, 60, 50.0);
}

// The body of frame i of a slow motion (known answer).
inline BodyParams TruthBody(const ScapeModel& m, int i) {
  BodyParams p;
  p.transl = Eigen::Vector3d(0.05 + 0.01 * i, -0.03, 0.0);
  p.body_pose = Eigen::VectorXd::Zero(m.skeleton.NumPoseDofs());
  p.body_pose[0] = 0.3 + 0.03 * i;
  if (p.body_pose.size() > 4) p.body_pose[4] = -0.2;
  p.betas = Eigen::Vector3d(0.6, -0.4, 0.0);
  return p;
}

inline std::string Png(const cv::Mat& image) {
  std::vector<uchar> buf;
  cv::imencode(".png", image, buf);
  return std::string(buf.begin(), buf.end());
}

inline std::vector<cv::Mat> RenderMasks(const ScapeModel& model, const CameraRig& rig,
                                        const BodyParams& body) {
  auto shared = std::make_shared<const ScapeModel>(model);
  BodyMesh mesh;
  EXPECT_TRUE(Synthesizer::Create(shared).value()->Synthesize(body, &mesh).ok());
  std::vector<cv::Mat> masks;
  EXPECT_TRUE(CpuRasterizer(CpuRasterizerOptions())
                  .Render(mesh.vertices, model.template_mesh.faces, rig.cameras, &masks)
                  .ok());
  return masks;
}

// Frames 0..n−1 of the motion seen by the rig.
inline std::vector<v1::Frame> MakeFrames(int n, const CameraRig& rig, int first_index = 0) {
  const auto model = TubeModelForServer();
  std::vector<v1::Frame> frames;
  for (int i = 0; i < n; ++i) {
    const std::vector<cv::Mat> masks = RenderMasks(*model, rig, TruthBody(*model, i));
    v1::Frame f;
    f.set_index(first_index + i);
    f.set_timestamp_s((first_index + i) / 30.0);
    for (int c = 0; c < rig.NumCameras(); ++c)
      (*f.mutable_views())[rig.cameras[c].name] = Png(masks[c]);
    frames.push_back(std::move(f));
  }
  return frames;
}

// Cheap search options (tests check the plumbing; one test checks recovery with more).
inline v1::FitOptions FastOptions() {
  v1::FitOptions o;
  o.mutable_cold()->set_particles(40);
  o.mutable_cold()->set_layers(5);
  o.mutable_track()->set_particles(24);
  o.mutable_track()->set_layers(3);
  o.set_threads(1);
  o.mutable_cold()->set_refine_sweeps(0);
  o.mutable_track()->set_refine_sweeps(0);
  o.set_low_detail_faces(0);
  return o;
}

// Options that keep a frame busy until it is cancelled (hundreds of layers).
inline v1::FitOptions SlowOptions() {
  v1::FitOptions o = FastOptions();
  o.mutable_cold()->set_particles(400);
  o.mutable_cold()->set_layers(200);
  return o;
}

inline server::ServerConfig TestConfig() {
  server::ServerConfig c;
  c.listen_address = "127.0.0.1:0";
  c.worker_threads = 2;
  c.max_concurrent_fits = 4;
  c.max_sessions = 16;
  c.shutdown_grace_s = 10;
  return c;
}

inline std::unique_ptr<server::Daemon> StartServer(const server::ServerConfig& config) {
  auto s = server::Daemon::Start(config, TubeModelForServer());
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? std::move(*s) : nullptr;
}

inline std::shared_ptr<grpc::Channel> Channel(int port) {
  return grpc::CreateChannel("127.0.0.1:" + std::to_string(port),
                             grpc::InsecureChannelCredentials());
}

inline std::unique_ptr<v1::ScapeFitter::Stub> Stub(int port) {
  return v1::ScapeFitter::NewStub(Channel(port));
}

inline v1::CreateSessionRequest SessionRequest(const CameraRig& rig, const v1::FitOptions& o) {
  v1::CreateSessionRequest r;
  RigToProto(rig, r.mutable_rig());
  *r.mutable_options() = o;
  return r;
}

// Polls `done` every 20 ms for at most `seconds`; true when it held (no assertion on wall time:
// the bound only keeps a broken daemon from hanging the test).
inline bool Eventually(const std::function<bool()>& done, double seconds = 60) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return done();
}

inline v1::Metrics GetMetrics(v1::ScapeFitter::Stub& stub) {
  grpc::ClientContext context;
  v1::Metrics m;
  EXPECT_TRUE(stub.GetMetrics(&context, {}, &m).ok());
  return m;
}

// One unary call by method name with raw message bytes (for grpc.health.v1, whose stubs are not
// installed), with a 30 s deadline.
inline grpc::Status RawUnary(const std::shared_ptr<grpc::Channel>& channel,
                             const std::string& method, const std::string& request,
                             std::string* response) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  return RawUnaryCall(channel, &context, method, request, response);
}

}  // namespace scape::testing
