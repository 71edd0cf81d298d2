// The daemon against real gRPC calls on an ephemeral loopback port: recovery through
// StreamFit, cancellation and deadlines, concurrent streams, capacity, jobs, Render, metrics (and
// the Prometheus endpoint through an HTTP client), health and reflection, idle sessions, sessions
// carrying on a sequence, shutdown during a stream, start-up errors.

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/geometry/mesh_ops.h"

#include "core/databases/procedural_body.h"
#include "core/fit/sequence_fitter.h"
#include "core/learn/scape_learner.h"
#include "core/measure/shape_controls.h"
#include "tests/server/daemon_fixture.h"
#include "tests/testing/small_model.h"

// Last: <resolv.h>, which httplib includes, defines `_res`, a name Eigen's headers use.
#include <httplib.h>

namespace scape::testing {
namespace {

using ::testing::HasSubstr;

// Streams `frames` through a new session; returns the results and the final status.
struct StreamOutcome {
  grpc::Status status;
  std::vector<v1::FrameResult> results;
  int64_t accepted = -1;  // trailing metadata
  int64_t max_pending = 0;
};

StreamOutcome StreamFrames(v1::ScapeFitter::Stub& stub, const std::string& session,
                           const std::vector<v1::Frame>& frames,
                           const std::function<void(int)>& after_result = {}) {
  StreamOutcome out;
  grpc::ClientContext context;
  auto stream = stub.StreamFit(&context);
  std::thread writer([&] {
    for (size_t i = 0; i < frames.size(); ++i) {
      v1::StreamFitRequest r;
      if (i == 0) r.set_session_id(session);
      *r.mutable_frame() = frames[i];
      if (!stream->Write(r)) return;
    }
    stream->WritesDone();
  });
  v1::StreamFitResponse response;
  while (stream->Read(&response)) {
    out.results.push_back(response.result());
    out.max_pending = std::max(out.max_pending, response.frames_pending());
    if (after_result) after_result(static_cast<int>(out.results.size()));
  }
  writer.join();
  out.status = stream->Finish();
  const auto& md = context.GetServerTrailingMetadata();
  const auto it = md.find(server::kFramesAcceptedKey);
  if (it != md.end()) out.accepted = std::stoll(std::string(it->second.data(), it->second.size()));
  return out;
}

std::string CreateSession(v1::ScapeFitter::Stub& stub, const CameraRig& rig,
                          const v1::FitOptions& o) {
  grpc::ClientContext context;
  v1::Session session;
  const grpc::Status s = stub.CreateSession(&context, SessionRequest(rig, o), &session);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return session.session_id();
}

class DaemonTest : public ::testing::Test {
 protected:
  void SetUp() override { Start(TestConfig()); }
  void Start(const server::ServerConfig& config) {
    server_ = StartServer(config);
    ASSERT_NE(server_, nullptr);
    stub_ = Stub(server_->port());
  }
  // A session with options `o` on rig_: the daemon's answer, and the session in `session`.
  grpc::Status NewSession(const v1::FitOptions& o, v1::Session* session) {
    grpc::ClientContext context;
    return stub_->CreateSession(&context, SessionRequest(rig_, o), session);
  }

  std::unique_ptr<server::Daemon> server_;
  std::unique_ptr<v1::ScapeFitter::Stub> stub_;
  CameraRig rig_ = SmallRing();
};

TEST_F(DaemonTest, SessionOptionsReportTheKinematicJumps) {
  for (const bool jumps : {true, false}) {
    v1::FitOptions o = FastOptions();
    if (!jumps) o.set_kinematic_jumps(false);
    v1::Session session;
    const grpc::Status s = NewSession(o, &session);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_TRUE(session.options().has_kinematic_jumps());  // the default is filled in
    EXPECT_EQ(session.options().kinematic_jumps(), jumps);
  }
}

TEST_F(DaemonTest, SessionOptionsReportTheMotionModel) {
  // Unset: the fitter's defaults are filled in; set: the session keeps them.
  v1::FitOptions o = FastOptions();
  o.clear_motion_prior_stddev();
  o.clear_motion_prediction();
  for (const bool set : {false, true}) {
    if (set) {
      o.set_motion_prior_stddev(0.2);
      o.set_motion_prediction(0.25);
    }
    v1::Session session;
    const grpc::Status s = NewSession(o, &session);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_TRUE(session.options().has_motion_prior_stddev());
    ASSERT_TRUE(session.options().has_motion_prediction());
    EXPECT_EQ(session.options().motion_prior_stddev(),
              set ? 0.2 : SequenceFitOptions().motion_prior_stddev);
    EXPECT_EQ(session.options().motion_prediction(),
              set ? 0.25 : SequenceFitOptions().motion_prediction);
  }
}

TEST_F(DaemonTest, SessionOptionsReportEachKindOfFramesRefinement) {
  // Unset: the defaults (SequenceFitOptions'); each kind can be set on its own.
  v1::FitOptions o = FastOptions();
  o.mutable_cold()->clear_refine_sweeps();
  o.mutable_track()->clear_refine_sweeps();
  for (const int cold : {-1, 2}) {
    if (cold >= 0) o.mutable_cold()->set_refine_sweeps(cold);
    v1::Session session;
    const grpc::Status s = NewSession(o, &session);
    ASSERT_TRUE(s.ok()) << s.error_message();
    const SequenceFitOptions defaults;
    EXPECT_EQ(session.options().cold().refine_sweeps(),
              cold >= 0 ? 2u : static_cast<uint32_t>(defaults.cold.refine_sweeps));
    EXPECT_EQ(session.options().track().refine_sweeps(),
              static_cast<uint32_t>(defaults.track.refine_sweeps));
  }
}

TEST_F(DaemonTest, SessionOptionsCarryEachKindOfFramesOutlineIterations) {
  // Unset: the defaults (SequenceFitOptions'); set: the value, for that kind of frame only.
  v1::FitOptions o = FastOptions();
  o.mutable_cold()->clear_outline_iterations();
  o.mutable_track()->clear_outline_iterations();
  for (const int track : {-1, 0, 7}) {
    if (track >= 0) o.mutable_track()->set_outline_iterations(track);
    v1::Session session;
    const grpc::Status s = NewSession(o, &session);
    ASSERT_TRUE(s.ok()) << s.error_message();
    const SequenceFitOptions defaults;
    EXPECT_EQ(session.options().track().outline_iterations(),
              track >= 0 ? static_cast<uint32_t>(track)
                         : static_cast<uint32_t>(defaults.track.contour.iterations));
    EXPECT_EQ(session.options().cold().outline_iterations(),
              static_cast<uint32_t>(defaults.cold.contour.iterations));
  }
}

TEST_F(DaemonTest, ModelInfoHealthAndReflection) {
  grpc::ClientContext context;
  v1::GetModelInfoRequest request;
  request.set_include_template(true);
  v1::ModelInfo info;
  ASSERT_TRUE(stub_->GetModelInfo(&context, request, &info).ok());
  const auto model = TubeModelForServer();
  EXPECT_EQ(info.vertices(), model->NumVertices());
  EXPECT_EQ(info.faces(), model->NumFaces());
  EXPECT_EQ(info.betas(), 3);
  EXPECT_EQ(info.dofs_size(), model->skeleton.NumPoseDofs());
  EXPECT_EQ(info.template_faces_size(), 3 * model->NumFaces());
  EXPECT_EQ(info.limits().max_concurrent_fits(), 4u);
  EXPECT_TRUE(SkeletonFromProto(info).ok());

  // grpc.health.v1: SERVING (status 1) for the server and the service.
  std::string reply;
  ASSERT_TRUE(RawUnary(Channel(server_->port()), "/grpc.health.v1.Health/Check", "", &reply).ok());
  EXPECT_EQ(reply, std::string("\x08\x01", 2));
  const std::string name = "scape.v1.ScapeFitter";
  ASSERT_TRUE(RawUnary(Channel(server_->port()), "/grpc.health.v1.Health/Check",
                       std::string("\x0a") + char(name.size()) + name, &reply)
                  .ok());
  EXPECT_EQ(reply, std::string("\x08\x01", 2));

  // Reflection lists the service (ServerReflectionRequest{list_services: ""}).
  grpc::CompletionQueue cq;
  grpc::GenericStub generic(Channel(server_->port()));
  grpc::ClientContext rc;
  rc.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  auto call = generic.PrepareCall(
      &rc, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  void* tag;
  bool ok;
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  grpc::Slice slice(std::string("\x3a\x00", 2));
  grpc::ByteBuffer req(&slice, 1), resp;
  call->Write(req, reinterpret_cast<void*>(2));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  call->Read(&resp, reinterpret_cast<void*>(3));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  std::vector<grpc::Slice> slices;
  (void)resp.Dump(&slices);
  std::string bytes;
  for (const grpc::Slice& s : slices)
    bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_THAT(bytes, HasSubstr("scape.v1.ScapeFitter"));
  call->WritesDone(reinterpret_cast<void*>(4));
  ASSERT_TRUE(cq.Next(&tag, &ok));
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(5));
  ASSERT_TRUE(cq.Next(&tag, &ok));
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
}

// Recovery through the daemon, at the resolution and search size of the one-frame fitter's test.
TEST_F(DaemonTest, StreamingASyntheticSequenceRecoversIt) {
  const CameraRig rig = MakeRingRig(4, 3.0, 1.0, Eigen::Vector3d(0, 0, 0.5), 160, 120, 50.0);
  v1::FitOptions o;
  o.mutable_cold()->set_particles(150);
  o.mutable_cold()->set_layers(16);
  o.mutable_track()->set_particles(80);
  o.mutable_track()->set_layers(6);
  o.set_threads(2);
  o.set_betas(3);
  o.set_return_vertices(true);
  const std::string session = CreateSession(*stub_, rig, o);
  const int n = 3;
  const StreamOutcome out = StreamFrames(*stub_, session, MakeFrames(n, rig));
  ASSERT_TRUE(out.status.ok()) << out.status.error_message();
  ASSERT_EQ(out.results.size(), size_t(n));
  EXPECT_EQ(out.accepted, n);
  const auto model = TubeModelForServer();
  auto synth = Synthesizer::Create(model).value();
  for (int i = 0; i < n; ++i) {
    const v1::FrameResult& r = out.results[i];
    EXPECT_EQ(r.index(), i);
    EXPECT_FALSE(r.has_error());
    EXPECT_EQ(r.tracked(), i > 0);
    EXPECT_GT(r.precision(), 0.9) << "frame " << i;
    EXPECT_GT(r.recall(), 0.9) << "frame " << i;
    ASSERT_EQ(r.views_size(), 4);
    // The fitted surface lies on the true one (the tube is symmetric about its axis: nearest
    // vertex, not correspondence).
    ASSERT_EQ(r.vertices_size(), 3 * model->NumVertices());
    BodyMesh truth;
    ASSERT_TRUE(synth->Synthesize(TruthBody(*model, i), &truth).ok());
    double sum = 0;
    for (int v = 0; v < model->NumVertices(); ++v) {
      const Eigen::RowVector3d p(r.vertices(3 * v), r.vertices(3 * v + 1), r.vertices(3 * v + 2));
      sum += (truth.vertices.rowwise() - p).rowwise().norm().minCoeff();
    }
    EXPECT_LT(sum / model->NumVertices(), 0.02) << "frame " << i;
  }
  // The session goes on tracking in a second stream, and counts its frames.
  const StreamOutcome more = StreamFrames(*stub_, session, MakeFrames(1, rig, /*first_index=*/n));
  ASSERT_TRUE(more.status.ok()) << more.status.error_message();
  ASSERT_EQ(more.results.size(), 1u);
  EXPECT_TRUE(more.results[0].tracked());
  // Closed with the sequence's posture-invariant shape from 3 of its frames: the tube in its rest
  // pose (its skeleton has no human joints to measure by), close to the true tube's rest shape.
  grpc::ClientContext cc;
  v1::CloseSessionRequest close;
  close.set_session_id(session);
  close.set_posture_invariant_shape_frames(3);
  v1::CloseSessionResponse closed;
  const grpc::Status cs = stub_->CloseSession(&cc, close, &closed);
  ASSERT_TRUE(cs.ok()) << cs.error_message();
  EXPECT_EQ(closed.frames_fitted(), n + 1);
  const v1::SequenceShape& shape = closed.posture_invariant_shape();
  EXPECT_EQ(shape.frames(), 3);
  EXPECT_EQ(shape.measurements_size(), 0);
  EXPECT_GE(shape.variation_mm(), 0);
  EXPECT_LT(shape.variation_mm(), 20);
  EXPECT_GT(shape.seconds(), 0);
  ASSERT_EQ(shape.vertices_size(), 3 * model->NumVertices());
  BodyParams rest = TruthBody(*model, 0);
  rest.body_pose.setZero();
  rest.global_orient.setZero();
  BodyMesh rest_truth;
  ASSERT_TRUE(synth->Synthesize(rest, &rest_truth).ok());
  Vertices got(model->NumVertices(), 3);
  for (int v = 0; v < model->NumVertices(); ++v)
    got.row(v) << shape.vertices(3 * v), shape.vertices(3 * v + 1), shape.vertices(3 * v + 2);
  const Vertices placed = AlignedOnto(got, rest_truth.vertices);
  EXPECT_LT((placed - rest_truth.vertices).rowwise().norm().mean(), 0.02);

  const v1::Metrics m = GetMetrics(*stub_);
  EXPECT_GE(m.frames_fitted(), n + 1);
  EXPECT_GT(m.evaluations_per_second(), 0);
  EXPECT_GT(m.fit_p50_s(), 0);
  bool saw_stream = false;
  for (const v1::MethodMetrics& mm : m.methods())
    if (mm.method() == "StreamFit") saw_stream = mm.requests() == 2 && mm.errors() == 0;
  EXPECT_TRUE(saw_stream);
}

TEST_F(DaemonTest, FitReturnsOneResultPerFrameInOrder) {
  v1::FitRequest request;
  RigToProto(rig_, request.mutable_rig());
  *request.mutable_options() = FastOptions();
  request.mutable_options()->set_return_silhouettes(true);
  request.mutable_options()->set_return_rest_joints(true);
  for (const v1::Frame& f : MakeFrames(3, rig_, 10)) *request.add_frames() = f;
  grpc::ClientContext context;
  v1::FitResponse response;
  const grpc::Status s = stub_->Fit(&context, request, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(response.results_size(), 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(response.results(i).index(), 10 + i);
    EXPECT_EQ(response.results(i).silhouettes_size(), 4);
    EXPECT_EQ(response.results(i).rest_joints_size(), TubeModelForServer()->skeleton.NumJoints());
    EXPECT_GT(response.results(i).evaluations(), 0);
  }
}

TEST_F(DaemonTest, RenderDrawsTheBodyInTheSessionsRig) {
  const std::string session = CreateSession(*stub_, rig_, FastOptions());
  const auto model = TubeModelForServer();
  const BodyParams body = TruthBody(*model, 2);
  v1::RenderRequest request;
  request.set_session_id(session);
  BodyParamsToProto(body, request.mutable_body());
  grpc::ClientContext context;
  v1::RenderResponse response;
  ASSERT_TRUE(stub_->Render(&context, request, &response).ok());
  const std::vector<cv::Mat> want = RenderMasks(*model, rig_, body);
  ASSERT_EQ(response.views_size(), 4);
  for (int c = 0; c < 4; ++c) {
    const std::string& png = response.views(c).png();
    const cv::Mat got =
        cv::imdecode(cv::Mat(1, int(png.size()), CV_8UC1, (void*)png.data()), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(got.type(), CV_8UC1);
    EXPECT_EQ(cv::countNonZero(got != want[c]), 0) << "camera " << c;
    EXPECT_EQ(response.views(c).foreground_pixels(), cv::countNonZero(want[c]));
  }
}

TEST_F(DaemonTest, CancellingAStreamStopsItsFitAndFreesTheWorker) {
  const std::string session = CreateSession(*stub_, rig_, SlowOptions());
  grpc::ClientContext context;
  auto stream = stub_->StreamFit(&context);
  v1::StreamFitRequest r;
  r.set_session_id(session);
  *r.mutable_frame() = MakeFrames(1, rig_)[0];
  ASSERT_TRUE(stream->Write(r));
  ASSERT_TRUE(Eventually([&] { return GetMetrics(*stub_).frames_running() == 1; }));
  context.TryCancel();
  v1::StreamFitResponse response;
  while (stream->Read(&response)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  // The fit stops within a layer: the worker and the slot come back, the session is free again.
  EXPECT_TRUE(Eventually([&] {
    const v1::Metrics m = GetMetrics(*stub_);
    return m.frames_running() == 0 && m.fits_admitted() == 0 && m.streams_open() == 0;
  }));
  const StreamOutcome again =
      StreamFrames(*stub_, CreateSession(*stub_, rig_, FastOptions()), MakeFrames(1, rig_));
  EXPECT_TRUE(again.status.ok()) << again.status.error_message();
}

TEST_F(DaemonTest, ADeadlineStopsAFitAndFreesTheWorker) {
  v1::FitRequest request;
  RigToProto(rig_, request.mutable_rig());
  *request.mutable_options() = SlowOptions();
  *request.add_frames() = MakeFrames(1, rig_)[0];
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(300));
  v1::FitResponse response;
  // The frame's search stops at the deadline and the call ends: past it, the client's own deadline
  // answers DEADLINE_EXCEEDED; a stopped result that reaches the client just before it is an OK
  // answer with every frame stopped (a loaded machine can order them either way).
  const grpc::Status status = stub_->Fit(&context, request, &response);
  if (status.ok()) {
    ASSERT_EQ(response.results_size(), 1);
    EXPECT_TRUE(response.results(0).stopped());
  } else {
    EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << status.error_message();
  }
  EXPECT_TRUE(Eventually([&] {
    const v1::Metrics m = GetMetrics(*stub_);
    return m.frames_running() == 0 && m.fits_admitted() == 0;
  }));
  // No frame ran to its end: the fit stopped on the deadline (or never started).
  const v1::Metrics m = GetMetrics(*stub_);
  EXPECT_EQ(m.frames_fitted(), m.frames_stopped());
}

TEST_F(DaemonTest, FourConcurrentStreamsEachGetTheirResultsInOrder) {
  const std::vector<v1::Frame> frames = MakeFrames(3, rig_);
  std::vector<StreamOutcome> outcomes(4);
  std::vector<std::thread> threads;
  for (int k = 0; k < 4; ++k)
    threads.emplace_back([&, k] {
      auto stub = Stub(server_->port());
      outcomes[k] = StreamFrames(*stub, CreateSession(*stub, rig_, FastOptions()), frames);
    });
  for (std::thread& t : threads) t.join();
  for (int k = 0; k < 4; ++k) {
    ASSERT_TRUE(outcomes[k].status.ok()) << k << ": " << outcomes[k].status.error_message();
    ASSERT_EQ(outcomes[k].results.size(), 3u);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(outcomes[k].results[i].index(), i);
    EXPECT_LE(outcomes[k].max_pending, 4);  // stream_queue_frames
  }
  EXPECT_EQ(GetMetrics(*stub_).frames_fitted(), 12);
}

TEST_F(DaemonTest, OverCapacityIsResourceExhausted) {
  server::ServerConfig c = TestConfig();
  c.max_concurrent_fits = 1;
  c.max_sessions = 2;
  Start(c);
  // One slow stream holds the only fit slot.
  const std::string session = CreateSession(*stub_, rig_, SlowOptions());
  grpc::ClientContext context;
  auto stream = stub_->StreamFit(&context);
  v1::StreamFitRequest r;
  r.set_session_id(session);
  *r.mutable_frame() = MakeFrames(1, rig_)[0];
  ASSERT_TRUE(stream->Write(r));
  ASSERT_TRUE(Eventually([&] { return GetMetrics(*stub_).fits_admitted() == 1; }));

  v1::FitRequest fit;
  RigToProto(rig_, fit.mutable_rig());
  *fit.add_frames() = MakeFrames(1, rig_)[0];
  grpc::ClientContext fc;
  v1::FitResponse fr;
  const grpc::Status fs = stub_->Fit(&fc, fit, &fr);
  EXPECT_EQ(fs.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_THAT(fs.error_message(), HasSubstr("max_concurrent_fits"));
  const std::string other = CreateSession(*stub_, rig_, FastOptions());
  grpc::ClientContext sc;
  auto second = stub_->StreamFit(&sc);
  v1::StreamFitResponse response;
  EXPECT_FALSE(second->Read(&response));
  EXPECT_EQ(second->Finish().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  grpc::ClientContext cc;
  v1::Session third;
  const grpc::Status cs = stub_->CreateSession(&cc, SessionRequest(rig_, FastOptions()), &third);
  EXPECT_EQ(cs.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_THAT(cs.error_message(), HasSubstr("max_sessions"));
  EXPECT_GE(GetMetrics(*stub_).rejected(), 3);
  context.TryCancel();
  while (stream->Read(&response)) {
  }
  stream->Finish();
}

TEST_F(DaemonTest, JobsRunInTheBackgroundAndReportProgress) {
  v1::SubmitJobRequest submit;
  RigToProto(rig_, submit.mutable_rig());
  *submit.mutable_options() = FastOptions();
  submit.set_label("three frames");
  for (const v1::Frame& f : MakeFrames(3, rig_)) *submit.add_frames() = f;
  grpc::ClientContext sc;
  v1::Job job;
  ASSERT_TRUE(stub_->SubmitJob(&sc, submit, &job).ok());
  EXPECT_EQ(job.frames_total(), 3);

  grpc::ClientContext wc;
  v1::WatchJobRequest watch;
  watch.set_job_id(job.job_id());
  watch.set_include_results(true);
  auto reader = stub_->WatchJob(&wc, watch);
  v1::JobUpdate update;
  std::vector<v1::FrameResult> results;
  v1::Job last;
  int updates = 0;
  while (reader->Read(&update)) {
    ++updates;
    last = update.job();
    for (const v1::FrameResult& r : update.new_results()) results.push_back(r);
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_GE(updates, 2);
  ASSERT_EQ(results.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(results[i].index(), i);

  grpc::ClientContext gc;
  v1::GetJobRequest get;
  get.set_job_id(job.job_id());
  get.set_include_results(true);
  v1::Job got;
  ASSERT_TRUE(stub_->GetJob(&gc, get, &got).ok());
  EXPECT_EQ(got.results_size(), 3);
  EXPECT_EQ(got.label(), "three frames");
  EXPECT_GT(got.finished_unix_s(), 0);

  grpc::ClientContext lc;
  v1::ListJobsRequest list;
  list.set_state(v1::JOB_STATE_SUCCEEDED);
  v1::ListJobsResponse listed;
  ASSERT_TRUE(stub_->ListJobs(&lc, list, &listed).ok());
  ASSERT_EQ(listed.jobs_size(), 1);
  EXPECT_EQ(listed.jobs(0).job_id(), job.job_id());
  EXPECT_EQ(listed.jobs(0).results_size(), 0);

  grpc::ClientContext cc;
  v1::CancelJobRequest cancel;
  cancel.set_job_id(job.job_id());
  v1::Job cancelled;
  const grpc::Status s = stub_->CancelJob(&cc, cancel, &cancelled);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(), HasSubstr("already ended"));
}

TEST_F(DaemonTest, CancelJobStopsARunningJob) {
  v1::SubmitJobRequest submit;
  RigToProto(rig_, submit.mutable_rig());
  *submit.mutable_options() = SlowOptions();
  for (const v1::Frame& f : MakeFrames(2, rig_)) *submit.add_frames() = f;
  grpc::ClientContext sc;
  v1::Job job;
  ASSERT_TRUE(stub_->SubmitJob(&sc, submit, &job).ok());
  ASSERT_TRUE(Eventually([&] { return GetMetrics(*stub_).frames_running() == 1; }));
  grpc::ClientContext cc;
  v1::CancelJobRequest cancel;
  cancel.set_job_id(job.job_id());
  v1::Job after;
  ASSERT_TRUE(stub_->CancelJob(&cc, cancel, &after).ok());
  v1::Job got;
  ASSERT_TRUE(Eventually([&] {
    grpc::ClientContext gc;
    v1::GetJobRequest get;
    get.set_job_id(job.job_id());
    return stub_->GetJob(&gc, get, &got).ok() && got.state() == v1::JOB_STATE_CANCELLED;
  }));
  EXPECT_LT(got.frames_done(), 2);
  EXPECT_TRUE(Eventually([&] { return GetMetrics(*stub_).frames_running() == 0; }));
}

TEST_F(DaemonTest, IdleSessionsExpire) {
  server::ServerConfig c = TestConfig();
  c.idle_session_timeout_s = 0.2;
  Start(c);
  const std::string session = CreateSession(*stub_, rig_, FastOptions());
  EXPECT_TRUE(Eventually([&] {
    grpc::ClientContext context;
    v1::CloseSessionRequest close;
    close.set_session_id(session);
    v1::CloseSessionResponse closed;
    // Closing would touch it: ask the metrics instead, then check the session is gone.
    return GetMetrics(*stub_).sessions_open() == 0;
  }));
  grpc::ClientContext context;
  v1::CloseSessionRequest close;
  close.set_session_id(session);
  v1::CloseSessionResponse closed;
  EXPECT_EQ(stub_->CloseSession(&context, close, &closed).error_code(),
            grpc::StatusCode::NOT_FOUND);
}

TEST_F(DaemonTest, ShutdownDuringAStreamAnswersEveryAcceptedFrame) {
  const std::string session = CreateSession(*stub_, rig_, FastOptions());
  std::thread stopper;
  const StreamOutcome out = StreamFrames(*stub_, session, MakeFrames(8, rig_), [&](int results) {
    if (results == 1) stopper = std::thread([&] { server_->Shutdown(30); });
  });
  stopper.join();
  EXPECT_TRUE(out.status.ok() || out.status.error_code() == grpc::StatusCode::UNAVAILABLE)
      << out.status.error_message();
  ASSERT_GE(out.accepted, 1);
  EXPECT_EQ(static_cast<int64_t>(out.results.size()), out.accepted);
  for (size_t i = 0; i < out.results.size(); ++i) {
    EXPECT_EQ(out.results[i].index(), static_cast<int64_t>(i));
    EXPECT_FALSE(out.results[i].has_error());
  }
  // Afterwards nothing answers.
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  v1::ModelInfo info;
  EXPECT_FALSE(stub_->GetModelInfo(&context, {}, &info).ok());
}

class AuthTest : public DaemonTest {
 protected:
  void SetUp() override {}
};

TEST_F(AuthTest, CallsWithoutTheTokenAreRejected) {
  const std::string file = ::testing::TempDir() + "/scaped_token_" + std::to_string(getpid());
  { std::ofstream(file) << "s3cret-token\n"; }
  server::ServerConfig c = TestConfig();
  c.auth_token_file = file;
  Start(c);
  {
    grpc::ClientContext context;
    v1::ModelInfo info;
    const grpc::Status s = stub_->GetModelInfo(&context, {}, &info);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_THAT(s.error_message(), HasSubstr("authorization"));
  }
  {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer wrong");
    v1::FitRequest fit;
    v1::FitResponse response;
    EXPECT_EQ(stub_->Fit(&context, fit, &response).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    auto stream = stub_->StreamFit(&context);
    v1::StreamFitResponse response;
    EXPECT_FALSE(stream->Read(&response));
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  grpc::ClientContext context;
  context.AddMetadata("authorization", "Bearer s3cret-token");
  v1::ModelInfo info;
  EXPECT_TRUE(stub_->GetModelInfo(&context, {}, &info).ok());
  // Health checks need no token (probes).
  std::string reply;
  EXPECT_TRUE(RawUnary(Channel(server_->port()), "/grpc.health.v1.Health/Check", "", &reply).ok());
}

// A daemon that cannot start says which flag and which value (a file, a renderer's name).
TEST_F(DaemonTest, ASessionCarriesOnASequenceFromItsStateAndBadStatesAreNamed) {
  // The state of a sequence after three frames, from a stream's results.
  const std::vector<v1::Frame> frames = MakeFrames(5, rig_);
  const std::string first = CreateSession(*stub_, rig_, FastOptions());
  const StreamOutcome whole = StreamFrames(*stub_, first, frames);
  ASSERT_TRUE(whole.status.ok()) << whole.status.error_message();
  ASSERT_EQ(whole.results.size(), 5u);
  ASSERT_TRUE(whole.results[2].tracked());
  v1::CreateSessionRequest request = SessionRequest(rig_, FastOptions());
  *request.mutable_start() = whole.results[2].params();
  *request.mutable_resume()->mutable_before_start() = whole.results[1].params();
  request.mutable_resume()->set_frames_fitted(3);
  *request.mutable_resume()->mutable_shape() = whole.results[2].sequence_shape();
  v1::Session carried;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->CreateSession(&context, request, &carried).ok());
  }
  // Frames 3 and 4 come out as they did on the unbroken stream.
  const StreamOutcome rest =
      StreamFrames(*stub_, carried.session_id(), {frames.begin() + 3, frames.end()});
  ASSERT_TRUE(rest.status.ok()) << rest.status.error_message();
  ASSERT_EQ(rest.results.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const v1::BodyParams& got = rest.results[i].params();
    const v1::BodyParams& want = whole.results[3 + i].params();
    ASSERT_EQ(got.body_pose_size(), want.body_pose_size());
    for (int j = 0; j < want.body_pose_size(); ++j)
      EXPECT_NEAR(got.body_pose(j), want.body_pose(j), 1e-9) << "frame " << 3 + i;
    for (int j = 0; j < want.betas_size(); ++j) EXPECT_NEAR(got.betas(j), want.betas(j), 1e-9);
  }
  // Without a start: the first frame fitted cold, the shape held by it and the next.
  v1::CreateSessionRequest chunk = SessionRequest(rig_, FastOptions());
  *chunk.mutable_resume()->mutable_shape() = whole.results[2].sequence_shape();
  chunk.mutable_resume()->set_frames_fitted(3);
  v1::Session chunk_session;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub_->CreateSession(&context, chunk, &chunk_session).ok());
  }
  const StreamOutcome cold =
      StreamFrames(*stub_, chunk_session.session_id(), {frames.begin() + 3, frames.end()});
  ASSERT_TRUE(cold.status.ok()) << cold.status.error_message();
  ASSERT_EQ(cold.results.size(), 2u);
  EXPECT_FALSE(cold.results[0].tracked());
  EXPECT_TRUE(cold.results[1].tracked());
  for (const v1::FrameResult& r : cold.results) {
    ASSERT_EQ(r.params().betas_size(), whole.results[2].sequence_shape_size());
    for (int b = 0; b < r.params().betas_size(); ++b)
      EXPECT_DOUBLE_EQ(r.params().betas(b), whole.results[2].sequence_shape(b));
  }
  const auto refused = [&](const v1::CreateSessionRequest& r) {
    grpc::ClientContext context;
    v1::Session s;
    const grpc::Status status = stub_->CreateSession(&context, r, &s);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    return status.error_message();
  };
  v1::CreateSessionRequest bad = request;
  bad.clear_start();  // a chunk fitted cold from a shared shape: the whole shape
  bad.mutable_resume()->mutable_shape()->RemoveLast();
  EXPECT_THAT(refused(bad), HasSubstr("resume.shape: 2 betas, the options' sequences have 3"));
  bad.mutable_resume()->clear_shape();
  EXPECT_THAT(refused(bad), HasSubstr("resume: needs start"));
  bad = request;
  bad.mutable_resume()->set_frames_fitted(-1);
  EXPECT_THAT(refused(bad), HasSubstr("resume.frames_fitted: -1"));
  bad = request;
  bad.mutable_resume()->mutable_before_start()->add_body_pose(0.1);
  EXPECT_THAT(refused(bad), HasSubstr("resume.before_start"));
  bad = request;
  for (int b = 0; b < 10; ++b) bad.mutable_resume()->add_shape(0);
  EXPECT_THAT(refused(bad), HasSubstr("resume.shape: 13 betas, the model has 3"));
}

TEST(MetricsEndpointTest, PrometheusScrapesCountRequestsFramesAndGauges) {
  server::ServerConfig config = TestConfig();
  config.metrics_address = "127.0.0.1:0";
  auto daemon = StartServer(config);
  ASSERT_NE(daemon, nullptr);
  ASSERT_GT(daemon->metrics_port(), 0);
  auto stub = Stub(daemon->port());
  const CameraRig rig = SmallRing();
  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext context;
    v1::ModelInfo info;
    ASSERT_TRUE(stub->GetModelInfo(&context, {}, &info).ok());
  }
  {
    v1::FitRequest request;  // no rig: INVALID_ARGUMENT
    grpc::ClientContext context;
    v1::FitResponse response;
    EXPECT_FALSE(stub->Fit(&context, request, &response).ok());
  }
  const std::string session = CreateSession(*stub, rig, FastOptions());
  ASSERT_TRUE(StreamFrames(*stub, session, MakeFrames(2, rig)).status.ok());

  httplib::Client http("127.0.0.1", daemon->metrics_port());
  const httplib::Result res = http.Get("/metrics");
  ASSERT_TRUE(res) << httplib::to_string(res.error());
  EXPECT_EQ(res->status, 200);
  EXPECT_THAT(res->get_header_value("Content-Type"), HasSubstr("text/plain; version=0.0.4"));
  const std::string& text = res->body;
  EXPECT_THAT(text, HasSubstr("scaped_requests_total{method=\"GetModelInfo\",code=\"OK\"} 2\n"));
  EXPECT_THAT(text,
              HasSubstr("scaped_requests_total{method=\"Fit\",code=\"INVALID_ARGUMENT\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("scaped_frames_total{outcome=\"ok\"} 2\n"));
  EXPECT_THAT(text, HasSubstr("scaped_frame_fit_seconds_count 2\n"));
  EXPECT_THAT(
      text,
      HasSubstr("scaped_request_duration_seconds_bucket{method=\"StreamFit\",le=\"+Inf\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("scaped_sessions_open 1\n"));
  EXPECT_THAT(text, HasSubstr("scaped_build_info{version=\""));
  // Every sample's family has its TYPE line before it, and histogram buckets never decrease.
  std::istringstream lines(text);
  std::string line, typed;
  std::map<std::string, double> last_bucket;
  int samples = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("# TYPE ", 0) == 0) {
      typed = line.substr(7, line.find(' ', 7) - 7);
      continue;
    }
    if (line.empty() || line[0] == '#') continue;
    ++samples;
    const std::string name = line.substr(0, line.find_first_of("{ "));
    EXPECT_EQ(name.rfind(typed, 0), 0u) << line << " after TYPE " << typed;
    const double value = std::stod(line.substr(line.rfind(' ') + 1));
    EXPECT_GE(value, 0) << line;
    if (name.size() > 7 && name.compare(name.size() - 7, 7, "_bucket") == 0) {
      const std::string series = line.substr(0, line.find("le="));
      if (last_bucket.count(series)) {
        EXPECT_GE(value, last_bucket[series]) << line;
      }
      last_bucket[series] = value;
    }
  }
  EXPECT_GT(samples, 30);
  // Only /metrics is served.
  const httplib::Result other = http.Get("/");
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 404);
  // After shutdown nothing listens.
  const int port = daemon->metrics_port();
  daemon->Shutdown(1);
  httplib::Client after("127.0.0.1", port);
  after.set_connection_timeout(2, 0);
  EXPECT_FALSE(after.Get("/metrics"));
}

TEST(DaemonStartTest, FailuresNameTheFlagAndTheFileOrName) {
  const std::string dir = ::testing::TempDir() + "/scaped_start_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  const std::string missing = dir + "/missing.pem";
  { std::ofstream(dir + "/dummy.pem") << "not checked before the CA is read\n"; }
  const auto start_error = [](const server::ServerConfig& c) {
    auto daemon = server::Daemon::Start(c, TubeModelForServer());
    EXPECT_FALSE(daemon.ok());
    if (daemon.ok()) return std::string();
    EXPECT_EQ(daemon.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(daemon.status().message());
  };
  server::ServerConfig c = TestConfig();
  c.renderer = "vulkan";
  EXPECT_THAT(start_error(c), HasSubstr("--renderer: expected cpu or osmesa, got \"vulkan\""));
  c = TestConfig();
  c.metrics_address = "nohost";
  EXPECT_THAT(start_error(c), HasSubstr("--metrics-address: \"nohost\" is not host:port"));
  c.metrics_address = "127.0.0.1:99999";
  EXPECT_THAT(start_error(c), HasSubstr("has no port in 0..65535"));
  c = TestConfig();
  c.auth_token_file = missing;
  EXPECT_THAT(start_error(c), HasSubstr("--auth-token-file: " + missing + ": cannot open"));
  c = TestConfig();
  c.tls_cert_file = missing;
  c.tls_key_file = dir + "/dummy.pem";
  EXPECT_THAT(start_error(c), HasSubstr("--tls-cert: " + missing + ": cannot open"));
  c.tls_cert_file = dir + "/dummy.pem";
  c.tls_key_file = missing;
  EXPECT_THAT(start_error(c), HasSubstr("--tls-key: " + missing + ": cannot open"));
  c.tls_key_file = dir + "/dummy.pem";
  c.tls_client_ca_file = missing;
  EXPECT_THAT(start_error(c), HasSubstr("--tls-client-ca: " + missing + ": cannot open"));
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

int Shell(const std::string& command) { return std::system(command.c_str()); }

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST_F(AuthTest, MutualTlsRejectsClientsWithoutACertificate) {
  if (Shell("openssl version > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "openssl not found: no mTLS test";
  const std::string d = ::testing::TempDir() + "/scaped_mtls_" + std::to_string(getpid());
  const std::string script =
      "set -e; rm -rf " + d + "; mkdir -p " + d + "; cd " + d +
      "; openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days 1 -subj "
      "/CN=test-ca"
      " 2>/dev/null"
      "; printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\\n' > san.ext"
      "; openssl req -newkey rsa:2048 -nodes -keyout server.key -out server.csr -subj /CN=localhost"
      " 2>/dev/null"
      "; openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem"
      " -days 1 -extfile san.ext 2>/dev/null"
      "; openssl req -newkey rsa:2048 -nodes -keyout client.key -out client.csr -subj /CN=client"
      " 2>/dev/null"
      "; openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem"
      " -days 1 2>/dev/null";
  if (Shell("bash -c \"" + script + "\"") != 0)
    GTEST_SKIP() << "openssl could not make certificates";
  server::ServerConfig c = TestConfig();
  c.tls_cert_file = d + "/server.pem";
  c.tls_key_file = d + "/server.key";
  c.tls_client_ca_file = d + "/ca.pem";
  Start(c);
  const auto call = [&](bool with_cert) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = ReadAll(d + "/ca.pem");
    if (with_cert) {
      ssl.pem_cert_chain = ReadAll(d + "/client.pem");
      ssl.pem_private_key = ReadAll(d + "/client.key");
    }
    grpc::ChannelArguments args;
    args.SetSslTargetNameOverride("localhost");
    auto stub = v1::ScapeFitter::NewStub(grpc::CreateCustomChannel(
        "127.0.0.1:" + std::to_string(server_->port()), grpc::SslCredentials(ssl), args));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    v1::ModelInfo info;
    return stub->GetModelInfo(&context, {}, &info);
  };
  EXPECT_FALSE(call(false).ok());
  const grpc::Status ok = call(true);
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  // And a plaintext client gets nowhere.
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
  v1::ModelInfo info;
  EXPECT_FALSE(stub_->GetModelInfo(&context, {}, &info).ok());
  std::error_code ec;
  std::filesystem::remove_all(d, ec);
}

// A daemon on a small procedural body model with intuitive shape controls: ModelInfo lists them,
// Render shapes its body from measurements, a fit keeps the measurements it is told; bad names are
// named, and a model without controls says so.
TEST(ShapeControlsServiceTest, ControlsThroughTheService) {
  auto learned = SmallProceduralModel(12, 30, 6);
  ASSERT_TRUE(learned.ok()) << learned.status();
  auto model = std::make_shared<ScapeModel>(std::move(*learned));
  ShapeControlOptions co;
  co.samples = 96;
  auto controls = LearnShapeControls(*model, co);
  ASSERT_TRUE(controls.ok()) << controls.status();
  model->controls = std::move(*controls);
  auto daemon = server::Daemon::Start(TestConfig(), model);
  ASSERT_TRUE(daemon.ok()) << daemon.status();
  auto stub = Stub((*daemon)->port());

  v1::ModelInfo info;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub->GetModelInfo(&context, {}, &info).ok());
  }
  ASSERT_EQ(info.controls_size(), 8);
  EXPECT_EQ(info.controls(0).name(), "height");
  EXPECT_EQ(info.controls(1).unit(), "kg");
  const double height = info.controls(0).mean() + info.controls(0).stddev();

  const CameraRig rig = MakeRingRig(4, 3.0, 1.0, Eigen::Vector3d(0, 0, 0.9), 80, 120, 50.0);
  v1::FitOptions options = FastOptions();
  options.set_betas(4);
  const std::string session = CreateSession(*stub, rig, options);
  v1::RenderRequest render;
  render.set_session_id(session);
  for (int i = 0; i < model->skeleton.NumPoseDofs(); ++i) render.mutable_body()->add_body_pose(0);
  (*render.mutable_measurements())["height"] = height;
  render.set_return_vertices(true);
  v1::RenderResponse rendered;
  {
    grpc::ClientContext context;
    const grpc::Status s = stub->Render(&context, render, &rendered);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  EXPECT_NEAR(rendered.measured().at("height"), height, 0.005);
  ASSERT_EQ(rendered.vertices_size(), 3 * model->NumVertices());
  double low = 1e9, high = -1e9;
  for (int v = 0; v < model->NumVertices(); ++v) {
    low = std::min(low, rendered.vertices(3 * v + 2));
    high = std::max(high, rendered.vertices(3 * v + 2));
  }
  EXPECT_GT(high - low, height - 0.1);  // the rest pose stands about as tall as the T-pose measures
  EXPECT_EQ(rendered.views_size(), 4);
  {
    (*render.mutable_measurements())["shoe_size"] = 44;
    grpc::ClientContext context;
    const grpc::Status s = stub->Render(&context, render, &rendered);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(),
                HasSubstr("measurements: shape controls: 'shoe_size' is not a control"));
  }

  // A fit told the height keeps it, whatever the silhouettes of another body say.
  BodyParams truth;
  truth.body_pose = Eigen::VectorXd::Zero(model->skeleton.NumPoseDofs());
  truth.betas = Eigen::VectorXd::Zero(model->NumBetas());
  truth.betas[0] = -1.0;
  std::vector<cv::Mat> masks = RenderMasks(*model, rig, truth);
  v1::FitRequest fit;
  RigToProto(rig, fit.mutable_rig());
  *fit.mutable_options() = options;
  (*fit.mutable_options()->mutable_known_measurements())["height"] = height;
  v1::Frame* frame = fit.add_frames();
  for (int c = 0; c < rig.NumCameras(); ++c)
    (*frame->mutable_views())[rig.cameras[c].name] = Png(masks[c]);
  v1::FitResponse fitted;
  {
    grpc::ClientContext context;
    const grpc::Status s = stub->Fit(&context, fit, &fitted);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  ASSERT_EQ(fitted.results_size(), 1);
  double fitted_height = 0;
  for (const auto& m : fitted.results(0).measurements())
    if (m.name() == "height") fitted_height = m.value();
  EXPECT_NEAR(fitted_height, height, 0.01);
  // A bad name is refused when the session is made.
  (*options.mutable_known_measurements())["wingspan"] = 1.8;
  {
    grpc::ClientContext context;
    v1::Session s;
    const grpc::Status st = stub->CreateSession(&context, SessionRequest(rig, options), &s);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(st.error_message(),
                HasSubstr("options.known_measurements: shape controls: 'wingspan'"));
  }
  daemon->reset();

  // The tube model has no controls.
  auto tube = StartServer(TestConfig());
  ASSERT_NE(tube, nullptr);
  auto tube_stub = Stub(tube->port());
  const CameraRig small = SmallRing();
  v1::FitOptions known = FastOptions();
  (*known.mutable_known_measurements())["height"] = 1.8;
  grpc::ClientContext context;
  v1::Session s;
  const grpc::Status st = tube_stub->CreateSession(&context, SessionRequest(small, known), &s);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
}

}  // namespace
}  // namespace scape::testing
