// Every request field is checked: each bad input gets its status code and a message
// naming the field, and the daemon keeps serving (and never drops a result it accepted).

#include <cmath>
#include <functional>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/server/daemon_fixture.h"

namespace scape::testing {
namespace {

using grpc::StatusCode;
using ::testing::HasSubstr;

class BadInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server::ServerConfig c = TestConfig();
    c.max_image_bytes = 20000;
    c.max_frames_per_request = 8;
    c.max_cameras = 8;
    server_ = StartServer(c);
    ASSERT_NE(server_, nullptr);
    stub_ = Stub(server_->port());
    good_ = MakeFrames(3, rig_);
  }
  void TearDown() override {
    // The daemon is still there and still fits.
    grpc::ClientContext context;
    v1::ModelInfo info;
    EXPECT_TRUE(stub_->GetModelInfo(&context, {}, &info).ok());
    v1::FitRequest request = BaseFit();
    grpc::ClientContext fc;
    v1::FitResponse response;
    const grpc::Status s = stub_->Fit(&fc, request, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(response.results_size(), 1);
  }

  v1::FitRequest BaseFit() const {
    v1::FitRequest r;
    RigToProto(rig_, r.mutable_rig());
    *r.mutable_options() = FastOptions();
    *r.add_frames() = good_[0];
    return r;
  }

  grpc::Status Fit(const std::function<void(v1::FitRequest*)>& mutate) {
    v1::FitRequest r = BaseFit();
    mutate(&r);
    grpc::ClientContext context;
    v1::FitResponse response;
    return stub_->Fit(&context, r, &response);
  }

  grpc::Status CreateSession(const std::function<void(v1::CreateSessionRequest*)>& mutate,
                             std::string* id = nullptr) {
    v1::CreateSessionRequest r = SessionRequest(rig_, FastOptions());
    mutate(&r);
    grpc::ClientContext context;
    v1::Session session;
    const grpc::Status s = stub_->CreateSession(&context, r, &session);
    if (id) *id = session.session_id();
    return s;
  }

  std::string NewSession() {
    std::string id;
    EXPECT_TRUE(CreateSession([](v1::CreateSessionRequest*) {}, &id).ok());
    return id;
  }

  // Streams the requests (the first carries `session` unless it is set already); returns the
  // status and the results' count.
  grpc::Status Stream(const std::string& session, std::vector<v1::StreamFitRequest> requests,
                      int* results = nullptr) {
    if (!requests.empty() && requests[0].session_id().empty()) requests[0].set_session_id(session);
    grpc::ClientContext context;
    auto stream = stub_->StreamFit(&context);
    std::thread writer([&] {
      for (const v1::StreamFitRequest& r : requests)
        if (!stream->Write(r)) return;
      stream->WritesDone();
    });
    v1::StreamFitResponse response;
    int n = 0;
    while (stream->Read(&response)) ++n;
    writer.join();
    if (results) *results = n;
    return stream->Finish();
  }

  static v1::StreamFitRequest Req(const v1::Frame& f) {
    v1::StreamFitRequest r;
    *r.mutable_frame() = f;
    return r;
  }

  // Frame 0 with camera `camera`'s view replaced.
  v1::Frame WithView(const std::string& camera, const std::string& bytes) const {
    v1::Frame f = good_[0];
    (*f.mutable_views())[camera] = bytes;
    return f;
  }

  void ExpectStatus(const grpc::Status& s, StatusCode code, const std::string& message) {
    EXPECT_EQ(s.error_code(), code) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr(message));
  }

  std::unique_ptr<server::Daemon> server_;
  std::unique_ptr<v1::ScapeFitter::Stub> stub_;
  CameraRig rig_ = SmallRing();
  std::vector<v1::Frame> good_;
};

TEST_F(BadInputTest, Images) {
  const cv::Mat mask =
      RenderMasks(*TubeModelForServer(), rig_, TruthBody(*TubeModelForServer(), 0))[2];
  cv::Mat colour;
  cv::cvtColor(mask, colour, cv::COLOR_GRAY2BGR);
  cv::Mat wide;
  mask.convertTo(wide, CV_16U, 256);
  const std::string png = Png(mask);
  const std::string session = NewSession();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {Png(colour),
       R"(frames[0].views["cam02"]: PNG is 3-channel, a single-channel mask is needed)"},
      {Png(cv::Mat(30, 40, CV_8UC1, cv::Scalar(255))),
       R"(frames[0].views["cam02"]: PNG is 40x30, camera cam02 is 80x60)"},
      {Png(wide), R"(frames[0].views["cam02"]: PNG is 16-bit, an 8-bit mask is needed)"},
      {png.substr(0, png.size() / 2), R"(frames[0].views["cam02"]: not a decodable PNG)"},
      {"GIF89a not a png at all", R"(frames[0].views["cam02"]: not a PNG)"},
      {"", R"(frames[0].views["cam02"]: empty)"},
      {std::string("\x89PNG\r\n\x1a\n", 8) + std::string(30000, 'x'),
       R"(frames[0].views["cam02"]: 30008 bytes, at most 20000)"},
  };
  for (const auto& entry : cases) {
    // Named apart: lambdas may not capture structured bindings before clang 16.
    const auto& bytes = entry.first;
    const auto& message = entry.second;
    SCOPED_TRACE(message);
    ExpectStatus(Fit([&](v1::FitRequest* r) { *r->mutable_frames(0) = WithView("cam02", bytes); }),
                 StatusCode::INVALID_ARGUMENT, message);
    int results = -1;
    ExpectStatus(Stream(session, {Req(WithView("cam02", bytes))}, &results),
                 StatusCode::INVALID_ARGUMENT, message);
    EXPECT_EQ(results, 0);
  }
}

TEST_F(BadInputTest, Frames) {
  v1::Frame unknown = good_[0];
  (*unknown.mutable_views())["camX"] = good_[0].views().at("cam00");
  v1::Frame none = good_[0];
  none.clear_views();
  v1::Frame empty = good_[0];
  for (auto& [name, bytes] : *empty.mutable_views())
    bytes = Png(cv::Mat(60, 80, CV_8UC1, cv::Scalar(0)));
  v1::Frame nan_time = good_[0];
  nan_time.set_timestamp_s(std::nan(""));
  v1::Frame negative = good_[0];
  negative.set_index(-1);
  const std::vector<std::pair<v1::Frame, std::string>> cases = {
      {unknown,
       R"(frames[0].views["camX"]: no camera of that name in the rig (cam00, cam01, cam02, cam03))"},
      {none, "frames[0].views: no views"},
      {empty, "frames[0].views: no view has a foreground pixel"},
      {nan_time, "frames[0].timestamp_s: not a finite number"},
      {negative, "frames[0].index: -1 is not in 0..2147483647"},
  };
  const std::string session = NewSession();
  for (const auto& entry : cases) {
    // Named apart: lambdas may not capture structured bindings before clang 16.
    const auto& frame = entry.first;
    const auto& message = entry.second;
    SCOPED_TRACE(message);
    ExpectStatus(Fit([&](v1::FitRequest* r) { *r->mutable_frames(0) = frame; }),
                 StatusCode::INVALID_ARGUMENT, message);
    ExpectStatus(Stream(session, {Req(frame)}), StatusCode::INVALID_ARGUMENT, message);
  }
  ExpectStatus(Fit([&](v1::FitRequest* r) {
                 r->mutable_frames(0)->set_index(5);
                 *r->add_frames() = good_[1];
                 r->mutable_frames(1)->set_index(3);
               }),
               StatusCode::INVALID_ARGUMENT,
               "frames[1].index: 3 is not after the previous frame's index 5");
  ExpectStatus(Fit([&](v1::FitRequest* r) { r->clear_frames(); }), StatusCode::INVALID_ARGUMENT,
               "frames: no frames");
  ExpectStatus(Fit([&](v1::FitRequest* r) {
                 r->clear_frames();
                 for (const v1::Frame& f : MakeFrames(9, rig_)) *r->add_frames() = f;
               }),
               StatusCode::INVALID_ARGUMENT, "frames: 9 frames, at most 8 per call");
}

TEST_F(BadInputTest, Rigs) {
  using Mutation = std::function<void(v1::Rig*)>;
  const std::vector<std::pair<Mutation, std::string>> cases = {
      {[](v1::Rig* r) { r->clear_cameras(); }, "rig.cameras: no cameras"},
      {[](v1::Rig* r) { r->mutable_cameras(0)->mutable_k()->RemoveLast(); },
       "rig.cameras[0].K: 8 values, 9 are needed"},
      {[](v1::Rig* r) { r->mutable_cameras(1)->set_t(2, std::nan("")); },
       "rig.cameras[1].t[2]: not a finite number"},
      {[](v1::Rig* r) { r->mutable_cameras(1)->set_name("cam00"); },
       R"(rig.cameras[1].name: "cam00" names two cameras)"},
      {[](v1::Rig* r) { r->mutable_cameras(0)->set_name("cam 0"); },
       R"(rig.cameras[0].name: "cam 0" is not 1..64 characters of [A-Za-z0-9_.-])"},
      {[](v1::Rig* r) { r->mutable_cameras(0)->set_width(0); },
       "rig.cameras[0].width: 0 is not in 1..8192"},
      {[](v1::Rig* r) { r->mutable_cameras(2)->mutable_dist()->Add(0.1); },
       "rig.cameras[2].dist: 6 values, 0, 4 or 5 are needed"},
      {[](v1::Rig* r) { r->mutable_cameras(3)->set_r(0, 2.0); }, "cam03"},
      {[](v1::Rig* r) { r->add_up(1); }, "rig.up: 4 values, 3 are needed"},
      {[](v1::Rig* r) {
         for (int i = 0; i < 5; ++i) {
           *r->add_cameras() = r->cameras(0);
           r->mutable_cameras(r->cameras_size() - 1)->set_name("extra" + std::to_string(i));
         }
       },
       "rig.cameras: 9 cameras, at most 8 are allowed"},
  };
  for (const auto& entry : cases) {
    // Named apart: lambdas may not capture structured bindings before clang 16.
    const auto& mutate = entry.first;
    const auto& message = entry.second;
    SCOPED_TRACE(message);
    ExpectStatus(CreateSession([&](v1::CreateSessionRequest* r) { mutate(r->mutable_rig()); }),
                 StatusCode::INVALID_ARGUMENT, message);
    ExpectStatus(Fit([&](v1::FitRequest* r) { mutate(r->mutable_rig()); }),
                 StatusCode::INVALID_ARGUMENT, message);
  }
  ExpectStatus(CreateSession([](v1::CreateSessionRequest* r) { r->clear_rig(); }),
               StatusCode::INVALID_ARGUMENT, "rig: missing");
}

TEST_F(BadInputTest, OptionsStartAndLabel) {
  using Mutation = std::function<void(v1::CreateSessionRequest*)>;
  const std::vector<std::pair<Mutation, std::string>> cases = {
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->mutable_cold()->set_particles(2); },
       "options.cold.particles: 2 is not in 4..10000"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->mutable_track()->set_layers(500); },
       "options.track.layers: 500 is not in 1..200"},
      {[](v1::CreateSessionRequest* r) {
         r->mutable_options()->mutable_cold()->set_refine_sweeps(21);
       },
       "options.cold.refine_sweeps: 21 is not in 0..20"},
      {[](v1::CreateSessionRequest* r) {
         r->mutable_options()->mutable_track()->set_outline_iterations(201);
       },
       "options.track.outline_iterations: 201 is not in 0..200"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_threads(999); },
       "options.threads: 999 is not in 1.."},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_betas(7); },
       "options.betas: 7 is not in 0..3"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_frame_time_budget_s(-1); },
       "options.frame_time_budget_s: -1 is not in [0, 3600]"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_cost_a(1.5); },
       "options.cost_a: 1.5 is not in (0, 1)"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_lost_threshold(2); },
       "options.lost_threshold: 2 is not in [0, 1]"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_shape_rounds(9); },
       "options.shape_rounds: 9 is not in 0..8"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_motion_prior_stddev(-0.1); },
       "options.motion_prior_stddev: -0.1 is not in [0, 1]"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_motion_prediction(1.5); },
       "options.motion_prediction: 1.5 is not in [0, 1]"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_supersample(3); },
       "options.supersample: 3 is not 1, 2 or 4"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_cold_restarts(0); },
       "options.cold_restarts: 0 is not in 1..16"},
      {[](v1::CreateSessionRequest* r) { r->mutable_options()->set_low_detail_faces(5); },
       "options.low_detail_faces: 5 is not 0 or in 100..1000000"},
      {[](v1::CreateSessionRequest* r) {
         r->mutable_start()->add_body_pose(0);
         r->mutable_start()->add_body_pose(0);
       },
       "start.body_pose: 2 values, 6 are needed"},
      {[](v1::CreateSessionRequest* r) { r->mutable_start()->add_betas(std::nan("")); },
       "start.betas[0]: not a finite number"},
      {[](v1::CreateSessionRequest* r) { r->set_label(std::string(200, 'x')); },
       "label: 200 characters, at most 128"},
  };
  for (const auto& entry : cases) {
    // Named apart: lambdas may not capture structured bindings before clang 16.
    const auto& mutate = entry.first;
    const auto& message = entry.second;
    SCOPED_TRACE(message);
    ExpectStatus(CreateSession(mutate), StatusCode::INVALID_ARGUMENT, message);
  }
}

TEST_F(BadInputTest, Sessions) {
  ExpectStatus(Stream("s-nope", {Req(good_[0])}), StatusCode::NOT_FOUND,
               R"(session_id: no session "s-nope")");
  ExpectStatus(Stream("", {Req(good_[0])}), StatusCode::INVALID_ARGUMENT, "session_id: empty");
  const std::string session = NewSession();
  ExpectStatus(Stream(session, {v1::StreamFitRequest()}), StatusCode::INVALID_ARGUMENT,
               "frames[0]: no frame");
  v1::StreamFitRequest other = Req(good_[1]);
  other.set_session_id("s-other");
  int results = -1;
  ExpectStatus(Stream(session, {Req(good_[0]), other}, &results), StatusCode::INVALID_ARGUMENT,
               R"(frames[1].session_id: "s-other" differs from the stream's session)");
  EXPECT_EQ(results, 1);  // the accepted frame's result came first
  ExpectStatus(Stream(session, {Req(good_[0])}), StatusCode::INVALID_ARGUMENT,
               "frames[0].index: 0 is not after the session's last frame 0");

  // One stream per session, and no closing under a stream.
  v1::CreateSessionRequest slow = SessionRequest(rig_, SlowOptions());
  grpc::ClientContext c1;
  v1::Session busy;
  ASSERT_TRUE(stub_->CreateSession(&c1, slow, &busy).ok());
  grpc::ClientContext context;
  auto stream = stub_->StreamFit(&context);
  v1::StreamFitRequest first = Req(good_[0]);
  first.set_session_id(busy.session_id());
  ASSERT_TRUE(stream->Write(first));
  ASSERT_TRUE(Eventually([&] { return GetMetrics(*stub_).frames_running() == 1; }));
  ExpectStatus(Stream(busy.session_id(), {Req(good_[1])}), StatusCode::FAILED_PRECONDITION,
               "already has a stream");
  grpc::ClientContext cc;
  v1::CloseSessionRequest close;
  close.set_session_id(busy.session_id());
  v1::CloseSessionResponse closed;
  ExpectStatus(stub_->CloseSession(&cc, close, &closed), StatusCode::FAILED_PRECONDITION,
               "has a stream");
  context.TryCancel();
  v1::StreamFitResponse response;
  while (stream->Read(&response)) {
  }
  stream->Finish();

  // A posture-invariant shape: out of range, or of a session that fitted nothing (left open).
  grpc::ClientContext c3;
  v1::Session idle;
  ASSERT_TRUE(stub_->CreateSession(&c3, SessionRequest(rig_, SlowOptions()), &idle).ok());
  close.set_session_id(idle.session_id());
  close.set_posture_invariant_shape_frames(65);
  grpc::ClientContext c4;
  ExpectStatus(stub_->CloseSession(&c4, close, &closed), StatusCode::INVALID_ARGUMENT,
               "posture_invariant_shape_frames: 65 is outside [0, 64]");
  close.set_posture_invariant_shape_frames(4);
  grpc::ClientContext c5;
  ExpectStatus(stub_->CloseSession(&c5, close, &closed), StatusCode::FAILED_PRECONDITION,
               "has fitted no frame");
  close.set_posture_invariant_shape_frames(0);
  grpc::ClientContext c6;
  EXPECT_TRUE(stub_->CloseSession(&c6, close, &closed).ok());

  grpc::ClientContext cc2;
  close.set_session_id("s-gone");
  ExpectStatus(stub_->CloseSession(&cc2, close, &closed), StatusCode::NOT_FOUND,
               R"(session_id: no session "s-gone")");
  v1::RenderRequest render;
  render.set_session_id("s-gone");
  grpc::ClientContext rc;
  v1::RenderResponse rendered;
  ExpectStatus(stub_->Render(&rc, render, &rendered), StatusCode::NOT_FOUND, "session_id");
  render.set_session_id(session);
  for (int i = 0; i < 5; ++i) render.mutable_body()->add_betas(0.1);
  grpc::ClientContext rc2;
  ExpectStatus(stub_->Render(&rc2, render, &rendered), StatusCode::INVALID_ARGUMENT,
               "body.betas: 5 values, the model has 3 shape components");
  render.clear_body();
  render.mutable_body()->add_transl(1);
  render.mutable_body()->add_transl(std::nan(""));
  render.mutable_body()->add_transl(1);
  grpc::ClientContext rc3;
  ExpectStatus(stub_->Render(&rc3, render, &rendered), StatusCode::INVALID_ARGUMENT,
               "body.transl[1]: not a finite number");
}

TEST_F(BadInputTest, ABadFrameEndsTheStreamAfterTheAcceptedFramesResults) {
  const std::string session = NewSession();
  int results = -1;
  const grpc::Status s =
      Stream(session, {Req(good_[0]), Req(good_[1]), Req(WithView("cam01", "junk"))}, &results);
  ExpectStatus(s, StatusCode::INVALID_ARGUMENT, R"(frames[2].views["cam01"]: not a PNG)");
  EXPECT_EQ(results, 2);
}

TEST_F(BadInputTest, Jobs) {
  grpc::ClientContext c1;
  v1::GetJobRequest get;
  get.set_job_id("j-nope");
  v1::Job job;
  ExpectStatus(stub_->GetJob(&c1, get, &job), StatusCode::NOT_FOUND, R"(job_id: no job "j-nope")");
  grpc::ClientContext c2;
  get.set_job_id("");
  ExpectStatus(stub_->GetJob(&c2, get, &job), StatusCode::INVALID_ARGUMENT, "job_id: empty");
  grpc::ClientContext c3;
  v1::CancelJobRequest cancel;
  cancel.set_job_id("j-nope");
  ExpectStatus(stub_->CancelJob(&c3, cancel, &job), StatusCode::NOT_FOUND, "job_id");
  grpc::ClientContext c4;
  v1::WatchJobRequest watch;
  watch.set_job_id("j-nope");
  auto reader = stub_->WatchJob(&c4, watch);
  v1::JobUpdate update;
  EXPECT_FALSE(reader->Read(&update));
  ExpectStatus(reader->Finish(), StatusCode::NOT_FOUND, "job_id");
  grpc::ClientContext c5;
  v1::ListJobsRequest list;
  list.set_state(static_cast<v1::JobState>(42));
  v1::ListJobsResponse listed;
  ExpectStatus(stub_->ListJobs(&c5, list, &listed), StatusCode::INVALID_ARGUMENT,
               "state: 42 is not a JobState");
  grpc::ClientContext c6;
  v1::SubmitJobRequest submit;
  RigToProto(rig_, submit.mutable_rig());
  *submit.add_frames() = WithView("cam03", Png(cv::Mat(60, 80, CV_8UC3, cv::Scalar(0, 0, 0))));
  ExpectStatus(stub_->SubmitJob(&c6, submit, &job), StatusCode::INVALID_ARGUMENT,
               R"(frames[0].views["cam03"]: PNG is 3-channel)");
}

}  // namespace
}  // namespace scape::testing
