// The flow of a StreamFit call without gRPC: read-ahead bounded by the queue, results in order,
// one write at a time, and each way a stream ends (client done, bad frame, frame out of order,
// drain, cancellation), never before the operations it decided were issued.

#include "server/stream_fit_flow.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace scape::server {
namespace {

using ::testing::HasSubstr;
using Actions = StreamFitFlow::Actions;

v1::FrameResult Result(int index) {
  v1::FrameResult r;
  r.set_index(index);
  return r;
}

// Decides the next operations and reports them issued at once, as the reactor does.
Actions Step(StreamFitFlow& flow) {
  Actions a = flow.Next();
  flow.Issued(a);
  return a;
}

// Reads a frame and accepts it with `index`; true when both happened.
bool ReadAndAccept(StreamFitFlow& flow, int64_t index) {
  const std::optional<int64_t> k = flow.ReadDone(true);
  if (!k) return false;
  return flow.Accept(absl::OkStatus(), index, "frames[" + std::to_string(*k) + "]");
}

TEST(StreamFitFlow, ReadsAheadAtMostQueueFramesAndAnswersInOrder) {
  StreamFitFlow flow(2);
  Actions a = Step(flow);
  EXPECT_TRUE(a.read);
  EXPECT_FALSE(a.write);
  EXPECT_FALSE(a.finish);

  ASSERT_TRUE(ReadAndAccept(flow, 10));
  EXPECT_TRUE(Step(flow).read);  // one pending: read on
  ASSERT_TRUE(ReadAndAccept(flow, 11));
  a = Step(flow);
  EXPECT_FALSE(a.read);  // two pending: the queue is full
  EXPECT_EQ(flow.pending(), 2);
  EXPECT_EQ(flow.accepted(), 2);

  flow.FitDone(Result(10));
  flow.FitDone(Result(11));
  a = Step(flow);
  EXPECT_TRUE(a.write);
  EXPECT_TRUE(a.read);  // answered frames make room
  EXPECT_EQ(flow.write_message()->result().index(), 10);
  EXPECT_EQ(flow.write_message()->frames_accepted(), 2);
  EXPECT_EQ(flow.write_message()->frames_pending(), 1);  // when frame 10's fit ended
  EXPECT_FALSE(Step(flow).write);                        // one write at a time
  flow.WriteDone();
  a = Step(flow);
  EXPECT_TRUE(a.write);
  EXPECT_EQ(flow.write_message()->result().index(), 11);
  EXPECT_EQ(flow.write_message()->frames_pending(), 0);
  EXPECT_EQ(flow.results(), 2);
}

TEST(StreamFitFlow, EndsOkOnceEveryFrameOfTheClientIsAnswered) {
  StreamFitFlow flow(4);
  Step(flow);
  ASSERT_TRUE(ReadAndAccept(flow, 0));
  Step(flow);
  EXPECT_FALSE(flow.ReadDone(false));  // the client's last frame was sent
  EXPECT_FALSE(Step(flow).finish);     // frame 0 still pends
  flow.FitDone(Result(0));
  Actions a = Step(flow);
  EXPECT_TRUE(a.write);
  EXPECT_FALSE(a.read);
  EXPECT_FALSE(a.finish);  // the write is outstanding
  flow.WriteDone();
  a = Step(flow);
  ASSERT_TRUE(a.finish);
  EXPECT_TRUE(a.finish->ok());
  EXPECT_FALSE(Step(flow).finish);  // decided once
}

TEST(StreamFitFlow, ABadFrameEndsTheStreamAfterTheResultsOfTheFramesBeforeIt) {
  StreamFitFlow flow(4);
  Step(flow);
  ASSERT_TRUE(ReadAndAccept(flow, 0));
  Step(flow);
  ASSERT_EQ(flow.ReadDone(true), 1);
  ASSERT_TRUE(Step(flow).read);  // frame 2 is on its way while frame 1 is checked
  EXPECT_FALSE(flow.Accept(absl::InvalidArgumentError("frames[1]: no frame"), 0, "frames[1]"));
  EXPECT_TRUE(flow.stopped());
  EXPECT_FALSE(flow.ReadDone(true));  // frame 2 is not taken
  Actions a = Step(flow);
  EXPECT_FALSE(a.read);
  EXPECT_FALSE(a.finish);  // frame 0 pends
  flow.FitDone(Result(0));
  ASSERT_TRUE(Step(flow).write);
  flow.WriteDone();
  a = Step(flow);
  ASSERT_TRUE(a.finish);
  EXPECT_EQ(a.finish->error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(a.finish->error_message(), "frames[1]: no frame");
  EXPECT_EQ(flow.accepted(), 1);
  EXPECT_EQ(flow.results(), 1);
}

TEST(StreamFitFlow, FramesMustComeAfterTheSessionsLastFrame) {
  StreamFitFlow flow(4);
  flow.set_last_index(7);
  Step(flow);
  ASSERT_EQ(flow.ReadDone(true), 0);
  EXPECT_FALSE(flow.Accept(absl::OkStatus(), 7, "frames[0]"));
  const Actions a = Step(flow);
  ASSERT_TRUE(a.finish);
  EXPECT_EQ(a.finish->error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(a.finish->error_message(),
            "frames[0].index: 7 is not after the session's last frame 7");
  EXPECT_EQ(flow.accepted(), 0);

  StreamFitFlow ordered(4);
  Step(ordered);
  ASSERT_TRUE(ReadAndAccept(ordered, 3));
  Step(ordered);
  ASSERT_EQ(ordered.ReadDone(true), 1);
  EXPECT_FALSE(ordered.Accept(absl::OkStatus(), 2, "frames[1]"));
  ordered.FitDone(Result(3));
  ASSERT_TRUE(Step(ordered).write);
  ordered.WriteDone();
  const Actions b = Step(ordered);
  ASSERT_TRUE(b.finish);
  EXPECT_EQ(b.finish->error_message(),
            "frames[1].index: 2 is not after the session's last frame 3");
}

TEST(StreamFitFlow, TheFirstErrorIsKept) {
  StreamFitFlow flow(4);
  Step(flow);
  ASSERT_TRUE(flow.ReadDone(true));
  Step(flow);
  ASSERT_TRUE(flow.ReadDone(true));
  flow.Fail(grpc::Status(grpc::StatusCode::UNAVAILABLE, "first"));
  flow.Fail(grpc::Status(grpc::StatusCode::INTERNAL, "second"));
  const Actions a = Step(flow);
  ASSERT_TRUE(a.finish);
  EXPECT_EQ(a.finish->error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(a.finish->error_message(), "first");
}

TEST(StreamFitFlow, ADrainStopsReadingAnswersTheAcceptedFramesAndSaysSo) {
  StreamFitFlow flow(4);
  Step(flow);
  ASSERT_TRUE(ReadAndAccept(flow, 0));
  Step(flow);  // a read is outstanding
  ASSERT_TRUE(flow.Drain());
  EXPECT_FALSE(flow.Drain());         // once
  flow.Drop();                        // the drain's reaction ran
  EXPECT_FALSE(flow.ReadDone(true));  // a frame read after the drain began is not accepted
  EXPECT_FALSE(Step(flow).read);
  flow.FitDone(Result(0));
  ASSERT_TRUE(Step(flow).write);
  flow.WriteDone();
  const Actions a = Step(flow);
  ASSERT_TRUE(a.finish);
  EXPECT_EQ(a.finish->error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(a.finish->error_message(), HasSubstr("accepted 1 frames and answered them"));
}

TEST(StreamFitFlow, ADrainAfterTheClientsLastFrameEndsOk) {
  StreamFitFlow flow(4);
  Step(flow);
  ASSERT_TRUE(ReadAndAccept(flow, 0));
  Step(flow);
  EXPECT_FALSE(flow.ReadDone(false));
  ASSERT_TRUE(flow.Drain());
  flow.Drop();
  flow.FitDone(Result(0));
  ASSERT_TRUE(Step(flow).write);
  flow.WriteDone();
  const Actions a = Step(flow);
  ASSERT_TRUE(a.finish);
  EXPECT_TRUE(a.finish->ok());
}

TEST(StreamFitFlow, ACancelledStreamSendsNoMoreResultsAndEndsCancelled) {
  StreamFitFlow flow(4);
  Step(flow);
  ASSERT_TRUE(ReadAndAccept(flow, 0));
  Step(flow);
  ASSERT_TRUE(ReadAndAccept(flow, 1));
  Step(flow);
  flow.FitDone(Result(0));
  ASSERT_TRUE(Step(flow).write);  // result 0 on the wire
  flow.Cancel();
  EXPECT_TRUE(flow.cancelled());
  EXPECT_FALSE(Step(flow).finish);  // frame 1 pends, the write is outstanding
  flow.FitDone(Result(1));
  EXPECT_EQ(flow.results(), 1);  // frame 1's result is dropped
  EXPECT_FALSE(Step(flow).finish);
  EXPECT_FALSE(flow.ReadDone(true));  // reads are no longer taken
  flow.WriteDone();
  const Actions a = Step(flow);
  EXPECT_FALSE(a.write);
  ASSERT_TRUE(a.finish);
  EXPECT_EQ(a.finish->error_code(), grpc::StatusCode::CANCELLED);
}

TEST(StreamFitFlow, NeverFinishesBeforeTheOperationsItDecidedAreIssued) {
  StreamFitFlow flow(4);
  const Actions read = flow.Next();
  ASSERT_TRUE(read.read);
  flow.Cancel();
  EXPECT_FALSE(flow.Next().finish);  // the read is decided but not issued
  flow.Issued(read);
  const Actions a = flow.Next();
  ASSERT_TRUE(a.finish);
  EXPECT_EQ(a.finish->error_code(), grpc::StatusCode::CANCELLED);
}

TEST(StreamFitFlow, AStreamEndedByItsReactorDecidesNothing) {
  StreamFitFlow flow(4);
  flow.EndNow();
  const Actions a = flow.Next();
  EXPECT_FALSE(a.read);
  EXPECT_FALSE(a.write);
  EXPECT_FALSE(a.finish);
  flow.Cancel();
  EXPECT_FALSE(flow.Next().finish);
  EXPECT_FALSE(flow.Drain());
}

}  // namespace
}  // namespace scape::server
