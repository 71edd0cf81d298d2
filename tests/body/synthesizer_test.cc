#include "core/body/synthesizer.h"

#include <numbers>
#include <random>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "core/body/rotation.h"
#include "core/databases/tube_model.h"

namespace scape {
namespace {

using ::testing::HasSubstr;

std::shared_ptr<const ScapeModel> Tube(int rings = 60, int segments = 40, int parts = 5) {
  TubeModelOptions o;
  o.rings = rings;
  o.segments = segments;
  o.parts = parts;
  o.betas = 6;
  return std::make_shared<const ScapeModel>(MakeTubeModel(o).value());
}

std::unique_ptr<Synthesizer> Make(std::shared_ptr<const ScapeModel> m,
                                  SynthesisPrecision precision = SynthesisPrecision::kDouble,
                                  FillOrdering ordering = FillOrdering::kMetis) {
  SynthesizerOptions o;
  o.precision = precision;
  o.ordering = ordering;
  auto s = Synthesizer::Create(std::move(m), o);
  EXPECT_TRUE(s.ok()) << s.status();
  return std::move(s).value();
}

BodyParams Zero(const ScapeModel& m) {
  BodyParams p;
  p.body_pose = Eigen::VectorXd::Zero(m.skeleton.NumPoseDofs());
  return p;
}

BodyParams Random(const ScapeModel& m, std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  BodyParams p = Zero(m);
  for (int i = 0; i < p.body_pose.size(); ++i) p.body_pose[i] = 0.4 * n(rng);
  p.betas = Eigen::VectorXd(m.NumBetas());
  for (int i = 0; i < p.betas.size(); ++i) p.betas[i] = n(rng);
  p.global_orient = Eigen::Vector3d(n(rng), n(rng), n(rng));
  p.transl = Eigen::Vector3d(n(rng), n(rng), n(rng));
  return p;
}

// The largest row norm, as √ of the largest squared one: GCC 12 warns (falsely) inside Eigen's
// AVX-512 square root of a whole column.
double MaxRowNorm(const Eigen::MatrixXd& m) {
  return std::sqrt(m.rowwise().squaredNorm().maxCoeff());
}

double Extent(const Vertices& v) {
  return (v.colwise().maxCoeff() - v.colwise().minCoeff()).norm();
}

TEST(Synthesizer, ZeroPoseMeanShapeReproducesTheTemplate) {
  auto model = Tube();
  for (FillOrdering ordering : {FillOrdering::kAmd, FillOrdering::kMetis}) {
    auto synth = Make(model, SynthesisPrecision::kDouble, ordering);
    BodyMesh out;
    ASSERT_TRUE(synth->Synthesize(Zero(*model), &out).ok());
    const double err = (out.vertices - model->template_mesh.vertices).cwiseAbs().maxCoeff();
    EXPECT_LE(err / Extent(model->template_mesh.vertices), 1e-9);
    // The joint regressor reproduces the rest joints.
    for (int j = 0; j < model->skeleton.NumJoints(); ++j) {
      EXPECT_NEAR((out.joints.row(j).transpose() - model->skeleton.joint(j).rest_position).norm(),
                  0, 1e-9);
    }
  }
  auto single = Make(model, SynthesisPrecision::kFloat);
  BodyMesh out;
  ASSERT_TRUE(single->Synthesize(Zero(*model), &out).ok());
  EXPECT_LE((out.vertices - model->template_mesh.vertices).cwiseAbs().maxCoeff() /
                Extent(model->template_mesh.vertices),
            2e-5);
}

TEST(Synthesizer, RigidMotionOfTheWholeBodyIsExact) {
  auto model = Tube();
  auto synth = Make(model);
  std::mt19937_64 rng(3);
  BodyParams p = Random(*model, rng);
  p.global_orient.setZero();
  p.transl.setZero();
  BodyMesh base;
  ASSERT_TRUE(synth->Synthesize(p, &base).ok());
  const Eigen::Vector3d root = model->skeleton.joint(0).rest_position;
  for (int trial = 0; trial < 5; ++trial) {
    BodyParams moved = p;
    moved.global_orient = Eigen::Vector3d::Random() * 2.0;
    moved.transl = Eigen::Vector3d::Random() * 5.0;
    BodyMesh out;
    ASSERT_TRUE(synth->Synthesize(moved, &out).ok());
    const Eigen::Matrix3d r = AxisAngleToMatrix(moved.global_orient);
    Vertices expect = ((base.vertices.rowwise() - root.transpose()) * r.transpose()).rowwise() +
                      (root + moved.transl).transpose();
    EXPECT_LE((out.vertices - expect).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    auto joints_expect = ((base.joints.rowwise() - root.transpose()) * r.transpose()).rowwise() +
                         (root + moved.transl).transpose();
    EXPECT_LE((out.joints - joints_expect).cwiseAbs().maxCoeff(), 1e-9);
  }
}

// Best rigid fit (Kabsch) of `a` onto `b`: returns the rotation and the largest residual.
std::pair<Eigen::Matrix3d, double> RigidFit(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
  const Eigen::RowVector3d ca = a.colwise().mean(), cb = b.colwise().mean();
  const Eigen::MatrixX3d a0 = a.rowwise() - ca, b0 = b.rowwise() - cb;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(a0.transpose() * b0,
                                        Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d r = svd.matrixV() * d * svd.matrixU().transpose();
  const Eigen::MatrixX3d fitted = (a0 * r.transpose()).rowwise() + cb;
  return {r, MaxRowNorm(fitted - b)};
}

TEST(Synthesizer, BendingOneJointMovesOnlyItsSubtreeAndFarPartsRigidly) {
  auto model = Tube(100, 48, 5);  // joints at z = 0.2, 0.4, 0.6, 0.8 (1 m tube)
  auto synth = Make(model);
  BodyParams rest = Zero(*model);
  BodyParams bent = rest;
  const int joint = 3;
  const double angle = 0.6;
  bent.body_pose[model->skeleton.DofOffset(joint)] = angle;  // about x
  BodyMesh a, b;
  ASSERT_TRUE(synth->Synthesize(rest, &a).ok());
  ASSERT_TRUE(synth->Synthesize(bent, &b).ok());
  const double joint_z = model->skeleton.joint(joint).rest_position.z();
  std::vector<int> upstream, far_down;
  for (int v = 0; v < model->NumVertices(); ++v) {
    const double z = model->template_mesh.vertices(v, 2);
    if (z < joint_z - 0.25) upstream.push_back(v);
    if (z > joint_z + 0.12) far_down.push_back(v);
  }
  double upstream_move = 0;
  for (int v : upstream)
    upstream_move = std::max(upstream_move, (a.vertices.row(v) - b.vertices.row(v)).norm());
  EXPECT_LT(upstream_move, 1e-3) << "metres";
  Eigen::MatrixX3d pa(far_down.size(), 3), pb(far_down.size(), 3);
  for (size_t i = 0; i < far_down.size(); ++i) {
    pa.row(i) = a.vertices.row(far_down[i]);
    pb.row(i) = b.vertices.row(far_down[i]);
  }
  const auto [r, residual] = RigidFit(pa, pb);
  EXPECT_LT(residual, 1e-3) << "metres";
  EXPECT_NEAR(Eigen::AngleAxisd(r).angle(), angle, 0.02);
  // The far part really moved: by about angle × lever arm.
  EXPECT_GT(MaxRowNorm(pa - pb), 0.1);
  // The downstream joint went round the bent joint.
  const Eigen::Vector3d j3 = a.joints.row(joint), j4a = a.joints.row(joint + 1),
                        j4b = b.joints.row(joint + 1);
  EXPECT_NEAR((j4b - j3).norm(), (j4a - j3).norm(), 5e-3);
  EXPECT_NEAR(std::acos((j4a - j3).normalized().dot((j4b - j3).normalized())), angle, 0.03);
}

TEST(Synthesizer, PoseRegressorsDeformNearTheJointOnly) {
  // The tube's Q are the skinning map's Jacobian at each face's centroid, constant per face: on a
  // coarse tube (100 rings) that discretisation leaves ~2 mm the global solve spreads far from the
  // joint at this bend; 200 rings (5 mm apart) bring it to ~0.1 mm.
  auto model = Tube(200, 48, 5);
  ScapeModel rigid = *model;
  SetIdentityPoseRegressors(&rigid, 2);
  auto with_q = Make(model);
  auto without_q = Make(std::make_shared<const ScapeModel>(rigid));
  BodyParams bent = Zero(*model);
  bent.body_pose[model->skeleton.DofOffset(2) + 1] = 0.8;
  BodyMesh a, b;
  ASSERT_TRUE(with_q->Synthesize(bent, &a).ok());
  ASSERT_TRUE(without_q->Synthesize(bent, &b).ok());
  const double joint_z = model->skeleton.joint(2).rest_position.z();
  double near = 0, far = 0;
  for (int v = 0; v < model->NumVertices(); ++v) {
    const double dz = std::abs(model->template_mesh.vertices(v, 2) - joint_z);
    const double d = (a.vertices.row(v) - b.vertices.row(v)).norm();
    if (dz < 0.03) near = std::max(near, d);
  }
  // Far-away vertices differ only by the rigid placement of their part: compare shapes after a
  // rigid fit.
  std::vector<int> far_ids;
  for (int v = 0; v < model->NumVertices(); ++v) {
    if (model->template_mesh.vertices(v, 2) > joint_z + 0.3) far_ids.push_back(v);
  }
  Eigen::MatrixX3d pa(far_ids.size(), 3), pb(far_ids.size(), 3);
  for (size_t i = 0; i < far_ids.size(); ++i) {
    pa.row(i) = a.vertices.row(far_ids[i]);
    pb.row(i) = b.vertices.row(far_ids[i]);
  }
  far = RigidFit(pa, pb).second;
  EXPECT_GT(near, 2e-3);      // the bulge is there (metres)
  EXPECT_LT(far, near / 10);  // and it is local
}

// The pose features are the entries of R − I (row-major), so regressors can make Q an exact
// rotation: on a two-part tube where every face depends on joint 1, Q = R_1 on the root part turns
// the whole body by R_1 (the child part turns with R_1 rigidly), and Q = R_1ᵀ on the child part
// instead cancels the bend (the template again).
TEST(Synthesizer, PoseRegressorsLinearInTheRotationExpressItExactly) {
  ScapeModel base = *Tube(40, 24, 2);  // mean shape: D = I
  SetIdentityPoseRegressors(&base, 1);
  const auto set_slopes = [](ScapeModel* m, int part, bool transposed) {
    for (int k = 0; k < m->NumFaces(); ++k) {
      if (m->face_part[k] != part) continue;
      ASSERT_EQ(m->NumPoseJoints(k), 1);
      ASSERT_EQ(m->pose_joints[m->pose_joint_offsets[k]], 1);
      const int nk = m->NumPoseFeatures(k);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          m->pose_coeffs[m->PoseCoeffOffset(k) + (3 * r + c) * nk + 1 +
                         (transposed ? 3 * c + r : 3 * r + c)] = 1.0;
    }
  };
  ScapeModel turns = base, cancels = base;
  set_slopes(&turns, 0, false);
  set_slopes(&cancels, 1, true);
  BodyParams bent = Zero(base);
  bent.body_pose[base.skeleton.DofOffset(1)] = 0.7;
  bent.body_pose[base.skeleton.DofOffset(1) + 1] = -0.4;
  bent.body_pose[base.skeleton.DofOffset(1) + 2] = 0.3;
  const Eigen::Matrix3d r = base.skeleton.Pose(bent).local_rotations[1];
  Eigen::RowVector3d root_centroid = Eigen::RowVector3d::Zero();
  int root_vertices = 0;
  std::vector<char> is_root(base.NumVertices(), 0);
  for (int k = 0; k < base.NumFaces(); ++k)
    if (base.face_part[k] == 0)
      for (int c = 0; c < 3; ++c) is_root[base.template_mesh.faces(k, c)] = 1;
  for (int v = 0; v < base.NumVertices(); ++v) {
    if (!is_root[v]) continue;
    root_centroid += base.template_mesh.vertices.row(v);
    ++root_vertices;
  }
  root_centroid /= root_vertices;
  const Vertices turned =
      ((base.template_mesh.vertices.rowwise() - root_centroid) * r.transpose()).rowwise() +
      root_centroid;
  const double extent = Extent(base.template_mesh.vertices);
  for (SynthesisPrecision precision : {SynthesisPrecision::kDouble, SynthesisPrecision::kFloat}) {
    const double tol = precision == SynthesisPrecision::kDouble ? 1e-9 : 2e-5;
    BodyMesh out;
    ASSERT_TRUE(
        Make(std::make_shared<const ScapeModel>(turns), precision)->Synthesize(bent, &out).ok());
    EXPECT_LE((out.vertices - turned).cwiseAbs().maxCoeff() / extent, tol);
    ASSERT_TRUE(
        Make(std::make_shared<const ScapeModel>(cancels), precision)->Synthesize(bent, &out).ok());
    EXPECT_LE((out.vertices - base.template_mesh.vertices).cwiseAbs().maxCoeff() / extent, tol);
    // Rigid parts (identity regressors) bend instead: far from both.
    ASSERT_TRUE(
        Make(std::make_shared<const ScapeModel>(base), precision)->Synthesize(bent, &out).ok());
    EXPECT_GT((out.vertices - turned).cwiseAbs().maxCoeff() / extent, 0.05);
    EXPECT_GT((out.vertices - base.template_mesh.vertices).cwiseAbs().maxCoeff() / extent, 0.05);
  }
}

TEST(Synthesizer, BetasChangeShapeAndMissingOnesAreZero) {
  auto model = Tube();
  auto synth = Make(model);
  BodyParams p = Zero(*model);
  BodyMesh mean, one, padded;
  ASSERT_TRUE(synth->Synthesize(p, &mean).ok());
  p.betas = Eigen::VectorXd::Zero(1);
  p.betas[0] = 2.0;
  ASSERT_TRUE(synth->Synthesize(p, &one).ok());
  p.betas = Eigen::VectorXd::Zero(model->NumBetas());
  p.betas[0] = 2.0;
  ASSERT_TRUE(synth->Synthesize(p, &padded).ok());
  EXPECT_GT(MaxRowNorm(one.vertices - mean.vertices), 5e-3);
  EXPECT_LE((one.vertices - padded.vertices).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Synthesizer, FloatAgreesWithDouble) {
  auto model = Tube();
  auto d = Make(model, SynthesisPrecision::kDouble);
  auto f = Make(model, SynthesisPrecision::kFloat, FillOrdering::kAmd);
  std::mt19937_64 rng(5);
  for (int i = 0; i < 5; ++i) {
    const BodyParams p = Random(*model, rng);
    BodyMesh a, b;
    ASSERT_TRUE(d->Synthesize(p, &a).ok());
    ASSERT_TRUE(f->Synthesize(p, &b).ok());
    EXPECT_LE((a.vertices - b.vertices).cwiseAbs().maxCoeff(), 2e-5 * Extent(a.vertices));
  }
}

// At the benchmark's size (12,502 vertices) the factor has wide relaxed supernodes, explicit zeros
// and padded dense blocks: the solves must stay exact in double and within float rounding in float.
TEST(Synthesizer, LargeMeshIsExactInDoubleAndCloseInFloat) {
  auto model = Tube(125, 100, 15);
  auto d = Make(model, SynthesisPrecision::kDouble);
  auto f = Make(model, SynthesisPrecision::kFloat);
  BodyMesh rest;
  ASSERT_TRUE(d->Synthesize(Zero(*model), &rest).ok());
  const double extent = Extent(model->template_mesh.vertices);
  EXPECT_LE((rest.vertices - model->template_mesh.vertices).cwiseAbs().maxCoeff() / extent, 1e-9);
  std::mt19937_64 rng(11);
  for (int i = 0; i < 3; ++i) {
    const BodyParams p = Random(*model, rng);
    BodyMesh a, b;
    ASSERT_TRUE(d->Synthesize(p, &a).ok());
    ASSERT_TRUE(f->Synthesize(p, &b).ok());
    const double err = MaxRowNorm(a.vertices - b.vertices);
    EXPECT_LE(err, 2e-6 * extent) << "float vs double: " << err * 1e6 << " um";
    EXPECT_LE((a.joints - b.joints).cwiseAbs().maxCoeff(), 2e-6 * extent);
  }
}

TEST(Synthesizer, ConcurrentCallsGiveTheSameResults) {
  auto model = Tube();
  auto synth = Make(model);
  std::mt19937_64 rng(9);
  std::vector<BodyParams> params;
  for (int i = 0; i < 8; ++i) params.push_back(Random(*model, rng));
  std::vector<BodyMesh> expect(params.size());
  for (size_t i = 0; i < params.size(); ++i)
    ASSERT_TRUE(synth->Synthesize(params[i], &expect[i]).ok());
  std::vector<std::thread> threads;
  std::vector<int> mismatches(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      BodyMesh out;
      for (int rep = 0; rep < 20; ++rep) {
        const size_t i = (t * 3 + rep) % params.size();
        if (!synth->Synthesize(params[i], &out).ok() || out.vertices != expect[i].vertices)
          ++mismatches[t];
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_THAT(mismatches, ::testing::Each(0));
}

// Each thread keeps the shape and pose terms of its last body and recomputes only what changed: a
// run of bodies that change one joint angle, the betas, the root only, or go back must give,
// bit for bit, what a thread with nothing kept gives.
TEST(Synthesizer, TermsKeptFromTheLastBodyGiveExactlyWhatAFreshThreadGives) {
  for (const SynthesisPrecision precision :
       {SynthesisPrecision::kDouble, SynthesisPrecision::kFloat}) {
    auto model = Tube(60, 40, 5);
    auto synth = Make(model, precision);
    std::mt19937_64 rng(21);
    std::vector<BodyParams> run;
    run.push_back(Random(*model, rng));
    for (int i = 0; i < model->skeleton.NumPoseDofs(); ++i) {
      BodyParams p = run.back();
      p.body_pose[i] += 0.05;
      run.push_back(p);
    }
    BodyParams p = run.back();
    p.betas[2] -= 0.3;  // new betas, same pose
    run.push_back(p);
    p.global_orient[2] += 0.2;  // the root only
    p.transl[0] += 0.1;
    run.push_back(p);
    run.push_back(run[3]);  // back to an earlier body
    run.push_back(run[0]);
    std::vector<BodyMesh> fresh(run.size());
    for (size_t i = 0; i < run.size(); ++i) {
      std::thread([&] { ASSERT_TRUE(synth->Synthesize(run[i], &fresh[i]).ok()); }).join();
    }
    BodyMesh out;
    for (size_t i = 0; i < run.size(); ++i) {
      ASSERT_TRUE(synth->Synthesize(run[i], &out).ok());
      EXPECT_EQ(out.vertices, fresh[i].vertices) << "body " << i;
      EXPECT_EQ(out.joints, fresh[i].joints) << "body " << i;
    }
    // The bodies do differ: a kept term that was wrongly reused would show.
    EXPECT_NE(fresh[1].vertices, fresh[2].vertices);
    EXPECT_NE(fresh[run.size() - 3].vertices, fresh[run.size() - 4].vertices);
  }
}

TEST(Synthesizer, BadParamsAreInvalidArgument) {
  auto model = Tube();
  auto synth = Make(model);
  BodyMesh out;
  BodyParams p = Zero(*model);
  p.body_pose.resize(3);
  auto s = synth->Synthesize(p, &out);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("body_pose"));
  p = Zero(*model);
  p.global_orient.y() = std::nan("");
  EXPECT_THAT(std::string(synth->Synthesize(p, &out).message()), HasSubstr("global_orient"));
}

TEST(Synthesizer, CreateRejectsAnInvalidModel) {
  ScapeModel broken = *Tube();
  broken.face_part[0] = 99;
  auto s = Synthesizer::Create(std::make_shared<const ScapeModel>(broken));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(std::string(s.status().message()), HasSubstr("face_part[0] = 99"));
  EXPECT_FALSE(Synthesizer::Create(nullptr).ok());
}

}  // namespace
}  // namespace scape
