#pragma once

// A fitted sequence as an animated glTF 2.0 binary (.glb) that Blender, three.js and the other glTF
// readers open: one mesh, the first frame's body, with one morph target per further frame (that
// frame's vertices less the first's) and an animation of the morph weights with one STEP keyframe
// per frame, so every frame shows exactly its fitted body (the SCAPE pose deformations included).
// Coordinates are converted from the project's world (metres, +Z up) to glTF's (metres, +Y up,
// right-handed): (x, y, z) → (x, z, −y).

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/geometry/mesh.h"

namespace scape {

// Writes `frames` (≥ 1 meshes, all with `faces` and the same vertex count; world, metres, +Z up) at
// `times` (seconds, one per frame, increasing) to `path`, through a temporary file renamed when
// complete. Errors name the path or the frame.
absl::Status WriteAnimatedGlb(const std::string& path, const Faces& faces,
                              const std::vector<Vertices>& frames,
                              const std::vector<double>& times);

// Reads such a file back: the frames' vertices (world, metres, +Z up, each the base plus its
// target), and their keyframe times. For checking what WriteAnimatedGlb wrote; errors name the
// file and what is missing.
absl::Status ReadAnimatedGlb(const std::string& path, Faces* faces, std::vector<Vertices>* frames,
                             std::vector<double>* times);

}  // namespace scape
