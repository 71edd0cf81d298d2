#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/scape_client.h"

namespace scape::client {
namespace {

// A chunk of a take whose results carry their take position in `index` and, as their one pose
// value, `pose` (so that results of one frame from two chunks can differ).
ChunkResults Chunk(int chunk, int chunks, int64_t first, int64_t end, double pose = 0) {
  ChunkResults c;
  c.chunk = chunk;
  c.chunks = chunks;
  c.first = first;
  c.end = end;
  for (int64_t p = first; p < end; ++p) {
    v1::FrameResult r;
    r.set_index(p);
    r.mutable_params()->add_body_pose(pose);
    c.results.push_back(r);
  }
  return c;
}

TEST(StitchTake, EachFrameComesOnceInOrderFromTheChunkThatOwnsIt) {
  // Three chunks of 12 frames with 2 frames of overlap, given out of order; chunk 1's results say
  // 0.1, chunk 2's 0.3.
  std::vector<ChunkResults> chunks = {Chunk(2, 3, 6, 12, 0.3), Chunk(0, 3, 0, 4, 0.0),
                                      Chunk(1, 3, 2, 8, 0.1)};
  std::vector<int64_t> order;
  std::vector<double> pose;
  auto stats = StitchTake(chunks, [&](const v1::FrameResult& r) {
    order.push_back(r.index());
    pose.push_back(r.params().body_pose(0));
  });
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_THAT(order, testing::ElementsAre(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11));
  // Frames 0–3 from chunk 0, 4–7 from chunk 1, 8–11 from chunk 2.
  EXPECT_THAT(pose, testing::ElementsAre(0, 0, 0, 0, 0.1, 0.1, 0.1, 0.1, 0.3, 0.3, 0.3, 0.3));
  EXPECT_EQ(stats->chunks, 3);
  EXPECT_EQ(stats->frames, 12);
  EXPECT_THAT(stats->ranges,
              testing::ElementsAre(testing::Pair(0, 4), testing::Pair(2, 8), testing::Pair(6, 12)));
  // Where they overlap, the chunks disagree by their poses' difference.
  ASSERT_EQ(stats->overlap_max_angle_rad.size(), 2u);
  EXPECT_DOUBLE_EQ(stats->overlap_max_angle_rad[0], 0.1);
  EXPECT_DOUBLE_EQ(stats->overlap_max_angle_rad[1], 0.2);
}

TEST(StitchTake, ATakeWithAChunkMissingRepeatedOrOutOfStepIsRefused) {
  const auto refused = [](std::vector<ChunkResults> chunks) {
    int calls = 0;
    auto stats = StitchTake(std::move(chunks), [&](const v1::FrameResult&) { ++calls; });
    EXPECT_EQ(calls, 0) << "results went out before the take was checked";
    return stats.ok() ? std::string("accepted") : std::string(stats.status().message());
  };
  EXPECT_THAT(refused({}), testing::HasSubstr("no chunks"));
  EXPECT_THAT(refused({Chunk(1, 2, 3, 8)}), testing::HasSubstr("the take has 2 chunks, 1 were"));
  EXPECT_THAT(refused({Chunk(0, 2, 0, 4), Chunk(0, 2, 0, 4)}),
              testing::HasSubstr("chunk 0 is given twice"));
  EXPECT_THAT(refused({Chunk(1, 2, 3, 8), Chunk(1, 2, 3, 8)}), testing::HasSubstr("no chunk 0"));
  EXPECT_THAT(refused({Chunk(0, 2, 0, 4), Chunk(1, 3, 3, 8)}),
              testing::HasSubstr("chunk 1 is of a take of 3 chunks, not 2"));
  // A gap between chunk 0's end and chunk 1's first frame.
  EXPECT_THAT(refused({Chunk(0, 2, 0, 4), Chunk(1, 2, 5, 8)}),
              testing::HasSubstr("do not follow chunk 0's"));
  // Fewer results than its frames.
  ChunkResults short_chunk = Chunk(1, 2, 3, 8);
  short_chunk.results.pop_back();
  EXPECT_THAT(refused({Chunk(0, 2, 0, 4), short_chunk}), testing::HasSubstr("holds 4 results"));
}

}  // namespace
}  // namespace scape::client
