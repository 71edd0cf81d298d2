#include "core/geometry/primitives.h"

#include <cmath>
#include <numbers>
#include <vector>

namespace scape {

TriMesh UvSphere(const Eigen::Vector3d& centre, double radius, int segments, int stacks) {
  TriMesh m;
  const int rings = stacks - 1;
  m.vertices.resize(segments * rings + 2, 3);
  m.vertices.row(0) = (centre + Eigen::Vector3d(0, 0, radius)).transpose();
  for (int j = 0; j < rings; ++j) {
    const double theta = std::numbers::pi * (j + 1) / stacks;
    for (int i = 0; i < segments; ++i) {
      const double phi = 2 * std::numbers::pi * i / segments;
      m.vertices.row(1 + j * segments + i) =
          (centre + radius * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                             std::sin(theta) * std::sin(phi), std::cos(theta)))
              .transpose();
    }
  }
  const int south = segments * rings + 1;
  m.vertices.row(south) = (centre - Eigen::Vector3d(0, 0, radius)).transpose();
  std::vector<Eigen::Vector3i> f;
  const auto ring = [&](int j, int i) { return 1 + j * segments + (i % segments); };
  for (int i = 0; i < segments; ++i) f.emplace_back(0, ring(0, i), ring(0, i + 1));
  for (int j = 0; j + 1 < rings; ++j) {
    for (int i = 0; i < segments; ++i) {
      const int a = ring(j, i), b = ring(j, i + 1), c = ring(j + 1, i), d = ring(j + 1, i + 1);
      f.emplace_back(a, c, d);
      f.emplace_back(a, d, b);
    }
  }
  for (int i = 0; i < segments; ++i)
    f.emplace_back(ring(rings - 1, i), south, ring(rings - 1, i + 1));
  m.faces.resize(static_cast<int>(f.size()), 3);
  for (int k = 0; k < static_cast<int>(f.size()); ++k) m.faces.row(k) = f[k].transpose();
  return m;
}

TriMesh RandomBlob(std::mt19937_64& rng, const Eigen::Vector3d& centre, double radius, int segments,
                   int stacks) {
  TriMesh m = UvSphere(Eigen::Vector3d::Zero(), 1.0, segments, stacks);
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> phase(0, 2 * std::numbers::pi);
  std::vector<Eigen::Vector3d> omega;
  std::vector<double> amp, ph;
  for (int k = 0; k < 6; ++k) {
    omega.push_back(Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized() * (1.5 + k));
    amp.push_back(0.25 / (1 + k));
    ph.push_back(phase(rng));
  }
  for (int i = 0; i < m.NumVertices(); ++i) {
    const Eigen::Vector3d d = m.vertices.row(i).transpose();
    double r = 1;
    for (int k = 0; k < 6; ++k) r += amp[k] * std::sin(omega[k].dot(d) + ph[k]);
    m.vertices.row(i) = (centre + radius * r * d).transpose();
  }
  return m;
}

}  // namespace scape
