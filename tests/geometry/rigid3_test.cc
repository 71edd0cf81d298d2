#include "core/geometry/rigid3.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace scape {
namespace {

// A random proper rotation and a translation within ±2 m.
Rigid3d RandomRigid(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Rigid3d b_from_a;
  b_from_a.rotation = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized().matrix();
  b_from_a.translation = 2.0 * Eigen::Vector3d(u(rng), u(rng), u(rng));
  return b_from_a;
}

TEST(Rigid3dTest, AppliesRotationThenTranslation) {
  Rigid3d b_from_a;
  b_from_a.rotation = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).matrix();
  b_from_a.translation = Eigen::Vector3d(1.0, 2.0, 3.0);
  EXPECT_LT((b_from_a * Eigen::Vector3d(1.0, 0.0, 0.0) - Eigen::Vector3d(1.0, 3.0, 3.0)).norm(),
            1e-15);
  EXPECT_EQ(b_from_a * Eigen::Vector3d::Zero(), b_from_a.translation);
  EXPECT_EQ(Rigid3d() * Eigen::Vector3d(4.0, 5.0, 6.0), Eigen::Vector3d(4.0, 5.0, 6.0));
}

TEST(Rigid3dTest, InverseUndoesTheTransform) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int i = 0; i < 20; ++i) {
    const Rigid3d b_from_a = RandomRigid(rng);
    const Rigid3d a_from_b = b_from_a.Inverse();
    const Eigen::Vector3d x_a(u(rng), u(rng), u(rng));
    EXPECT_LT((a_from_b * (b_from_a * x_a) - x_a).norm(), 1e-12);
    EXPECT_LT((b_from_a * (a_from_b * x_a) - x_a).norm(), 1e-12);
    EXPECT_NEAR(a_from_b.rotation.determinant(), 1.0, 1e-12);
  }
}

}  // namespace
}  // namespace scape
