#include "core/util/json.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace scape {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;

TEST(JsonTest, WritesVectorsInOrderAndMatricesRowByRow) {
  EXPECT_EQ(JsonArray(Eigen::Vector3d(1, 2.5, -3)).dump(), "[1.0,2.5,-3.0]");
  EXPECT_EQ(JsonArray(Eigen::VectorXd()).dump(), "[]");
  Eigen::Matrix<double, 2, 3> m;
  m << 1, 2, 3, 4, 5, 6;
  EXPECT_EQ(JsonArray(m).dump(), "[1.0,2.0,3.0,4.0,5.0,6.0]");
  EXPECT_EQ(JsonArray<nlohmann::ordered_json>(m.row(1)).dump(), "[4.0,5.0,6.0]");
}

TEST(JsonTest, ReadsBackWhatItWrites) {
  Eigen::Matrix3d m;
  m << 1, 2, 3, 4, 5, 6, 7, 8, 9;
  auto back = MatrixFromJson(JsonArray(m), "m", 3, 3);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, m);
  const json o = {{"v", {0.5, 1}}};
  auto v = VectorMemberFromJson(o, "v", "", {2});
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_EQ(*v, Eigen::Vector2d(0.5, 1));
  const nlohmann::ordered_json ordered = {{"a", {{"m", JsonArray(m)}}}};
  auto nested = MatrixMemberFromJson(ordered["a"], "m", "a", 3, 3);
  ASSERT_TRUE(nested.ok()) << nested.status();
  EXPECT_EQ(*nested, m);
}

TEST(JsonTest, ErrorsNameTheJsonPath) {
  const json o = json::parse(R"({"K": [1, 2], "t": [0, "x", 2], "s": "no"})");
  EXPECT_THAT(MatrixMemberFromJson(o, "K", "cameras[1]", 3, 3).status().message(),
              HasSubstr("cameras[1].K: expected 9 numbers (got 2)"));
  EXPECT_THAT(VectorMemberFromJson(o, "t", "cameras[0]").status().message(),
              HasSubstr("cameras[0].t[1]: expected a number (got \"x\")"));
  EXPECT_THAT(VectorMemberFromJson(o, "s", "").status().message(),
              HasSubstr("s: expected an array of numbers"));
  EXPECT_THAT(VectorMemberFromJson(o, "tt", "cameras[0]").status().message(),
              HasSubstr("cameras[0].tt: missing"));
  EXPECT_THAT(VectorFromJson(o["K"], "dist", {4, 5}).status().message(),
              HasSubstr("dist: expected 4 or 5 numbers (got 2)"));
  EXPECT_EQ(VectorFromJson(o["K"], "k").status().code(), absl::StatusCode::kOk);
}

}  // namespace
}  // namespace scape
