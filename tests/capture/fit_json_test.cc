#include "core/capture/fit_json.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace scape {
namespace {

using ::testing::HasSubstr;

TEST(FrameFitJson, RoundTripsAndNamesBadFields) {
  FrameFitResult f;
  f.frame = 7;
  f.timestamp_s = 0.25;
  f.params.transl = Eigen::Vector3d(1, 2, 3);
  f.params.global_orient = Eigen::Vector3d(0.1, 0.2, 0.3);
  f.params.body_pose = Eigen::VectorXd::LinSpaced(4, -1, 1);
  f.params.betas = Eigen::Vector2d(0.5, -0.25);
  f.joints = {{"pelvis", Eigen::Vector3d(0, 0, 1)}, {"head", Eigen::Vector3d(0, 0.1, 1.6)}};
  f.measurements = {{"height", 1.7}, {"volume", 0.07}};
  f.views = {"a", "b"};
  f.per_view = {{0.1, 0.9, 0.8}, {0.2, 0.7, 0.6}};
  f.precision = 0.8;
  f.recall = 0.7;
  f.cost = 0.15;
  f.evaluations = 1234;
  f.seconds = 1.5;
  f.tracked = true;
  auto back = FrameFitFromJson(FrameFitToJson(f));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->frame, 7);
  EXPECT_EQ(back->params.body_pose, f.params.body_pose);
  EXPECT_EQ(back->params.betas, f.params.betas);
  EXPECT_EQ(back->params.transl, f.params.transl);
  ASSERT_EQ(back->joints.size(), 2u);
  EXPECT_EQ(back->views, f.views);
  EXPECT_DOUBLE_EQ(back->per_view[1].precision, 0.7);
  EXPECT_EQ(back->evaluations, 1234);
  EXPECT_TRUE(back->tracked);
  EXPECT_FALSE(back->stopped);
  EXPECT_FALSE(FrameFitFromJson("[1, 2]").ok());
  auto bad = FrameFitFromJson(R"({"frame": 1, "timestamp_s": 0, "betas": [], "body_pose": "x"})");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(),
              HasSubstr("frame fit JSON: body_pose: expected an array of numbers"));
  auto joint = FrameFitFromJson(
      R"({"frame": 1, "timestamp_s": 0, "betas": [], "body_pose": [], "global_orient": [0, 0, 0],
          "transl": [0, 0, 0], "joints": {"head": [0, 1]}})");
  ASSERT_FALSE(joint.ok());
  EXPECT_THAT(joint.status().message(), HasSubstr("joints.head: expected 3 numbers (got 2)"));
}

TEST(FrameFitJson, WritesOneLineWithSortedKeys) {
  FrameFitResult f;
  f.params.body_pose = Eigen::VectorXd::Zero(2);
  const std::string line = FrameFitToJson(f);
  EXPECT_EQ(line.find('\n'), std::string::npos);
  EXPECT_EQ(line.rfind("{\"betas\":[],\"body_pose\":[0.0,0.0],\"cost\":", 0), 0u) << line;
}

TEST(FrameFitJson, ABodyNeedsOnlyItsFourParameterFields) {
  // A start body (`scape fit --start`) has no frame or timestamp, and a frames.jsonl line's other
  // fields are ignored.
  auto body = BodyParamsFromJson(
      R"({"betas": [0.5], "body_pose": [0.1, 0.2], "global_orient": [0, 0, 1.5],
          "transl": [0.1, -0.2, 0.3]})");
  ASSERT_TRUE(body.ok()) << body.status();
  EXPECT_EQ(body->betas.size(), 1);
  EXPECT_DOUBLE_EQ(body->body_pose[1], 0.2);
  EXPECT_DOUBLE_EQ(body->global_orient[2], 1.5);
  EXPECT_DOUBLE_EQ(body->transl[1], -0.2);
  auto short_transl = BodyParamsFromJson(
      R"({"betas": [], "body_pose": [], "global_orient": [0, 0, 0], "transl": [1, 2]})");
  ASSERT_FALSE(short_transl.ok());
  EXPECT_THAT(short_transl.status().message(),
              HasSubstr("body JSON: transl: expected 3 numbers (got 2)"));
  auto missing = BodyParamsFromJson(R"({"betas": [], "body_pose": [], "transl": [1, 2, 3]})");
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.status().message(), HasSubstr("body JSON: global_orient: missing"));
  // A frame line still needs its frame number.
  EXPECT_FALSE(FrameFitFromJson(R"({"betas": [], "body_pose": [], "global_orient": [0, 0, 0],
                                     "transl": [1, 2, 3]})")
                   .ok());
}

TEST(BodyParamsJson, WritesTheFieldsInOrderAndReadsThemBack) {
  BodyParams p;
  p.body_pose = Eigen::Vector2d(0.1, 0.2);
  p.global_orient = Eigen::Vector3d(0, 0, 1);
  p.transl = Eigen::Vector3d(1, 2, 3);
  p.betas = Eigen::VectorXd::Constant(1, -0.5);
  nlohmann::ordered_json o = nlohmann::ordered_json::object();
  AddBodyParamsJson(p, &o, /*with_betas=*/false);
  EXPECT_EQ(o.dump(),
            R"({"body_pose":[0.1,0.2],"global_orient":[0.0,0.0,1.0],"transl":[1.0,2.0,3.0]})");
  auto no_betas = BodyParamsFromJsonObject(o, "p", BodyJsonFields::kAllButBetas);
  ASSERT_TRUE(no_betas.ok()) << no_betas.status();
  EXPECT_EQ(no_betas->betas.size(), 0);
  EXPECT_EQ(no_betas->transl, p.transl);
  EXPECT_THAT(BodyParamsFromJsonObject(o, "p", BodyJsonFields::kAll).status().message(),
              HasSubstr("p.betas: missing"));
  AddBodyParamsJson(p, &o);
  auto all = BodyParamsFromJsonObject(o, "p", BodyJsonFields::kAll);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->betas, p.betas);
  EXPECT_EQ(all->body_pose, p.body_pose);
}

TEST(BodyParamsJson, AnyFieldMayBeAbsentOrEmpty) {
  const nlohmann::json j = nlohmann::json::parse(R"({"transl": [], "betas": [1]})");
  auto p = BodyParamsFromJsonObject(j, "", BodyJsonFields::kAny);
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->betas.size(), 1);
  EXPECT_EQ(p->body_pose.size(), 0);
  EXPECT_EQ(p->transl, Eigen::Vector3d::Zero());
  EXPECT_EQ(p->global_orient, Eigen::Vector3d::Zero());
  const nlohmann::json bad = nlohmann::json::parse(R"({"global_orient": [1, 2]})");
  EXPECT_THAT(BodyParamsFromJsonObject(bad, "f: [0]", BodyJsonFields::kAny).status().message(),
              HasSubstr("f: [0].global_orient: expected 0 or 3 numbers (got 2)"));
  EXPECT_THAT(BodyParamsFromJsonObject(nlohmann::json(3), "f: [1]", BodyJsonFields::kAny)
                  .status()
                  .message(),
              HasSubstr("f: [1]: expected an object"));
}

}  // namespace
}  // namespace scape
