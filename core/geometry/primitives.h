#pragma once

// Closed test surfaces with known geometry, for tests and benchmarks (synthetic scenes with known
// answers rather than checked-in files).

#include <random>

#include <Eigen/Core>

#include "core/geometry/mesh.h"

namespace scape {

// A closed UV sphere (faces counter-clockwise from outside): segments·(stacks − 1) + 2 vertices,
// 2·segments·(stacks − 1) faces (6,400: 80 × 41; 25,600: 160 × 81).
TriMesh UvSphere(const Eigen::Vector3d& centre, double radius, int segments, int stacks);

// A random star-shaped closed blob: the unit sphere's vertices moved radially by a sum of six
// sinusoids (radius varies by about ±40%), scaled by `radius` and moved to `centre`.
TriMesh RandomBlob(std::mt19937_64& rng, const Eigen::Vector3d& centre, double radius, int segments,
                   int stacks);

}  // namespace scape
