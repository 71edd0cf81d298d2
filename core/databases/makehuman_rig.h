#pragma once

// MakeHuman's default rig on the project's 15 parts (the mapping is in core/databases/makehuman.h,
// "Mapping onto the project's 15 parts"): which bone drives each of our joints, the part each bone
// belongs to, the template's joints and skin weights, and posing a body by linear blend skinning.
// Internal to the MakeHuman importer.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/body/human_skeleton.h"
#include "core/body/skeleton.h"
#include "core/databases/database.h"
#include "core/databases/makehuman.h"
#include "core/databases/makehuman_files.h"
#include "core/geometry/mesh.h"

namespace scape::makehuman_internal {

// The bones that drive our joints, in HumanPart order; the pelvis "driver" is the bone whose head
// is the pelvis joint (the root bone itself rotates the whole body).
inline constexpr std::array<const char*, kNumHumanParts> kDriverBones = {
    "spine05",      "spine03",      "neck01",       "upperarm01.L", "lowerarm01.L",
    "wrist.L",      "upperarm01.R", "lowerarm01.R", "wrist.R",      "upperleg01.L",
    "lowerleg01.L", "foot.L",       "upperleg01.R", "lowerleg01.R", "foot.R"};

// The default rig: its bones, their parts and the bones the importer needs by name.
struct Rig {
  SkeletonFile bones;                        // bones parents first, joints as vertex groups
  std::array<int, kNumHumanParts> driver{};  // per HumanPart, the bone that drives its joint
  std::vector<int> bone_part;                // per bone, the HumanPart its vertices belong to
  int root_bone = 0;
  std::array<int, 2> hand_tip{};  // finger3-1.L/R: the hands' directions
  std::array<int, 2> clavicle{};  // clavicle.L/R: ancestors of the upper arms in the chest part
  SkinWeights weights;            // per body vertex, its bones' weights

  int NumBones() const { return static_cast<int>(bones.bone_names.size()); }
};

// The rig of a skeleton file (read from `path`, which errors name): the driving bones and the
// parts (a bone belongs to the part of its nearest driving ancestor, the root to the pelvis), the
// hand tips and the clavicles. `weights` stays empty.
absl::StatusOr<Rig> BindRig(SkeletonFile bones, const std::string& path);

// A subject's rest body from its morphed base mesh (#V by 3, MakeHuman frame and units): the
// body's first `num_body` vertices and the bone heads (the means of their joints' vertex groups)
// in the body frame, metres, standing on z = 0 with the pelvis joint above the origin.
MakeHumanBody RestBody(const Rig& rig, const Vertices& morphed, int num_body);

// Our 15 joints on the template body: HumanJoints() with the rest positions of its joints and the
// arm joints' frames turned onto its rest arms (MakeHumanGenerator::Template describes them).
std::vector<Joint> TemplateJoints(const Rig& rig, const MakeHumanBody& body);

// The template database's skin weights onto our parts (#V by kNumHumanParts: each vertex's bone
// weights summed per part) and each face's part (the part its corners weigh most in).
void SetPartWeights(const Rig& rig, const Faces& faces, int num_body, Database* db);

// MakeHumanGenerator::PoseBody: linear blend skinning of a rest body by a pose, #V by 3, body
// frame, metres; `joints` (optional) receives our joints' posed positions. InvalidArgument names a
// pose or body that does not fit the rig.
absl::StatusOr<Vertices> SkinBody(const Rig& rig, const MakeHumanBody& body,
                                  const MakeHumanPose& pose, Vertices* joints);

}  // namespace scape::makehuman_internal
