#pragma once

// The MakeHuman database importer: realistic subjects and poses from a MakeHuman data folder (the
// CC0 hm08 base mesh, its shape targets, the default skeleton, its skin weights and the shipped BVH
// poses; see ../shared/makehuman/SOURCE.md). Nothing of MakeHuman is stored in the repository:
// every file is read from the folder at run time. The importer's parts, each internal to it:
// makehuman_files (reading MakeHuman's files), makehuman_subjects (modifiers and targets),
// makehuman_rig (the rig on our parts, skinning), makehuman_poses (BVH and sampled poses); the
// generator below composes them, and MakeMakeHumanDatabase builds the database.
//
// Frames and units. MakeHuman works in decimetres with +Y up; its character faces +Z and its left
// is +X. The project's body frame is metres, +Z up, facing +Y, left at −X, so
//   p_body = 0.1 · (−x, z, y)                 (a proper rotation and a scale)
// MakeHuman's BVH poses are Z-up and face −Y (left at +X): p_body = 0.1 · (−X, −Y, Z). Every body
// is placed standing on z = 0 with its pelvis joint above the origin.
//
// Subjects. A subject is a set of MakeHuman modifier values. Targets are sparse per-vertex offsets
// ("index dx dy dz" per line); a subject's mesh is the base mesh plus the weighted sum of its
// targets. Macro targets are named by the macro variables they depend on, and each name component
// contributes a factor to the target's weight:
//   macrodetails/<race>-<gender>-<age>.target                       race · gender · age
//   macrodetails/universal-<gender>-<age>-<muscle>-<weight>.target   gender · age · muscle · weight
//   macrodetails/height/<gender>-<age>-<muscle>-<weight>-<min|max>height.target    … · height
//   macrodetails/proportions/<gender>-<age>-<muscle>-<weight>-<uncommon|ideal>proportions.target
//   breast/female-<age>-<muscle>-<weight>-<min|average|max>cup-<min|average|max>firmness.target
// with gender: female = 1 − g, male = g; age a: baby/child/young/old by linear interpolation
// between a = 0 (1 year), 0.1875 (10 years), 0.5 (25 years) and 1 (90 years); muscle, weight, cup
// size and firmness: min/average/max by linear interpolation over [0, 0.5] and [0.5, 1]; height and
// proportions: min (uncommon) = max(0, 1 − 2v), max (ideal) = max(0, 2v − 1); races normalized to
// sum 1. A combination without a file (e.g. the average cup and firmness, baby proportions) adds
// nothing. The other modifiers (modifiers/*_modifiers.json) map a value v in [−1, 1] to the target
// "<group>/<target>-<min>" with weight −v when v < 0 and "<group>/<target>-<max>" with weight v
// when v > 0, or a value in [0, 1] to "<group>/<target>" when the modifier has no min/max.
//
// Skeleton and posing. The joints of the default rig (rigs/default.mhskel) are the means of their
// vertex groups (joint cubes of the base mesh), computed on each subject's morphed mesh. Posing is
// linear blend skinning with the rig's 163 bones and its skin weights (rigs/default_weights.mhw,
// normalized per vertex). Bone rotations are expressed in world-aligned axes (the BVH convention: a
// bone's rest frame is the world frame), so a bone's world rotation is the product of the local
// rotations along its chain and rotates its vertices about its head. A BVH file's rest pose is
// MakeHuman's (its rotations are in this convention); only its rotations are used, matched to the
// bones by name (a BVH joint the rig lacks passes its rotation on to its children; a bone the file
// lacks follows its parent). Its offsets and translations are ignored: posing keeps the pelvis
// joint in place.
//
// Mapping onto the project's 15 parts (HumanPart). One bone drives each of our 14 non-root joints;
// every other bone belongs to the part of its nearest driving ancestor (the root bone to the
// pelvis):
//   chest = spine03 (with spine02, spine01, breasts, clavicles, shoulder01), head = neck01 (neck,
//   head, jaw, eyes, face, tongue), upper arm = upperarm01 (+02), forearm = lowerarm01 (+02),
//   hand = wrist (metacarpals, fingers), thigh = upperleg01 (+02), shin = lowerleg01 (+02),
//   foot = foot (toes); pelvis = root, spine05, spine04, pelvis.L/R.
// Our joints sit at the heads of the driving bones, the pelvis joint at the head of spine05. Poses
// given in our skeleton's DOFs rotate exactly the driving bones, so such meshes are the linear
// blend skinning of our 15 parts with the template's skin weights.

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/body/body_params.h"
#include "core/body/skeleton.h"
#include "core/databases/database.h"
#include "core/geometry/mesh.h"

namespace scape {

namespace makehuman_internal {
struct Data;  // what MakeHumanGenerator::Load read and built (makehuman.cc)
}  // namespace makehuman_internal

// Options of the MakeHuman database generator.
struct MakeHumanOptions {
  std::string data_dir;      // MakeHuman data folder (3dobjs/, targets/, modifiers/, rigs/, poses/)
  int pose_count = 320;      // pose-set size (shipped BVH poses first, then sampled poses), >= 1
  int shape_subjects = 160;  // shape-set size, >= 1
  uint64_t seed = 1;         // everything deterministic for a given seed

  // Names the first bad field.
  absl::Status Validate() const;
};

// A MakeHuman character: its modifier values. The defaults are MakeHuman's neutral human.
struct MakeHumanSubject {
  // Macro modifiers, each in [0, 1].
  double gender = 0.5;       // 0 = female, 1 = male
  double age = 0.5;          // 0 = 1 year, 0.1875 = 10, 0.5 = 25, 1 = 90 years (MakeHumanAgeYears)
  double muscle = 0.5;       // 0 = minimum, 0.5 = average, 1 = maximum muscle
  double weight = 0.5;       // 0 = minimum, 0.5 = average, 1 = maximum weight
  double height = 0.5;       // 0 = short, 0.5 = average, 1 = tall for the sex and age
  double proportions = 0.5;  // 0 = uncommon, 0.5 = regular, 1 = ideal body proportions
  // Ethnic mix, each >= 0 with a positive sum (normalized when used).
  double african = 1.0 / 3.0;
  double asian = 1.0 / 3.0;
  double caucasian = 1.0 / 3.0;
  // Breast macro modifiers in [0, 1] (0.5 = average); they only act through the female targets.
  double breast_size = 0.5;
  double breast_firmness = 0.5;
  // Measure, limb and other modifiers by MakeHuman name: "<group>/<target>-<min>|<max>" with a
  // value in [−1, 1] (e.g. "measure/measure-waist-circ-decr|incr"), or "<group>/<target>" with a
  // value in [0, 1] for one-sided ones. Absent modifiers are 0. See ModifierNames().
  std::map<std::string, double> modifiers;
};

// Age in years of MakeHuman's age value (piecewise linear: 0 → 1, 0.5 → 25, 1 → 90), and back.
double MakeHumanAgeYears(double age_value);
double MakeHumanAgeValue(double years);

// A subject's body in MakeHuman's rest pose, in the project's body frame, metres.
struct MakeHumanBody {
  Vertices vertices;    // #V by 3, the body mesh (the template's vertices and faces)
  Vertices bone_heads;  // #B by 3, rest head of each MakeHuman bone (MakeHumanGenerator::BoneName)
  Vertices joints;      // kNumHumanParts by 3, rest positions of our joints (HumanPart order)
};

// The share of a shoulder's rotation that its clavicle takes in poses made from our DOFs. The
// scapulohumeral rhythm (Inman, Saunders & Abbott 1944) gives the shoulder girdle about a third of
// an arm's elevation; the value was chosen on held-out BVH poses with scape bench learn.
inline constexpr double kShoulderRhythm = 0.3;

// A pose of MakeHuman's skeleton.
struct MakeHumanPose {
  std::string name;  // e.g. "bvh/sit01" or "sampled/017"
  // #B rotations, parent_from_bone of each MakeHuman bone about its head in world-aligned axes of
  // the body frame (identity = rest). The root bone's rotation orients the whole body.
  std::vector<Eigen::Matrix3d> bone_rotations;
  // Displacement of the pelvis joint from its rest position, metres, body frame.
  Eigen::Vector3d transl = Eigen::Vector3d::Zero();
  // The params it was made from (PoseFromParams); empty for BVH poses. Every part's rotation is
  // exactly that of the template skeleton's forward kinematics; the shoulder joints, which ride on
  // the clavicles, are not where the skeleton puts them (PoseBody returns the joints).
  std::optional<BodyParams> params;
};

// Loaded MakeHuman data: generates subjects, bodies and poses. Read-only once loaded; every method
// is const and may be called from several threads (target files are parsed on first use and
// cached).
class MakeHumanGenerator {
 public:
  using Subject = MakeHumanSubject;
  using Body = MakeHumanBody;
  using Pose = MakeHumanPose;

  // Reads 3dobjs/base.obj, rigs/default.mhskel, rigs/default_weights.mhw,
  // modifiers/*_modifiers.json and poses/*.bvh (optional folder) from `data_dir`, and builds the
  // template. Target files are read when first needed. Errors name the file and the problem.
  static absl::StatusOr<MakeHumanGenerator> Load(const std::string& data_dir);

  MakeHumanGenerator(MakeHumanGenerator&&) noexcept;
  MakeHumanGenerator& operator=(MakeHumanGenerator&&) noexcept;
  ~MakeHumanGenerator();

  // The template: the neutral subject in MakeHuman's rest pose (an A-pose: arms about 50° below
  // horizontal, forearms bent some 40° forward), its face parts (HumanPart indices), our 15 joints
  // (names, parents, DOFs and limits of HumanJoints(); rest positions from the MakeHuman joints)
  // and skin weights onto our 15 parts (#V by 15, rows sum to 1). No meshes. The arm joints'
  // frames turn HumanJoints' T-pose axes onto the rest arm (x along the bone: −x points down the
  // left arm, +x down the right one), and the elbow's z axis onto its hinge, so the DOFs keep their
  // meaning: shoulder x twist, y raise in the frontal plane, z swing; elbow z flexion, x twist;
  // wrist y, z. The other joints' frames are the identity.
  const Database& Template() const;
  // The skeleton of Template().joints.
  const Skeleton& TemplateSkeleton() const;
  // The template subject's body (NeutralSubject()).
  const Body& TemplateBody() const;

  // MakeHuman's bones, in an order where every bone follows its parent (root first).
  int NumBones() const;
  const std::string& BoneName(int b) const;
  int BoneParent(int b) const;  // −1 for the root
  int BonePart(int b) const;    // HumanPart the bone's vertices belong to
  // Names of the non-macro modifiers whose targets exist in the data folder.
  std::vector<std::string> ModifierNames() const;

  // MakeHuman's neutral human (all defaults).
  static Subject NeutralSubject() { return Subject{}; }
  // A subject of a plausible adult population: both sexes equally (gender within 0.1 of 0 or 1),
  // ages 18–70 years, stature N(1.765, 0.07) m for men and N(1.635, 0.065) m for women (the height
  // value is solved for it, since MakeHuman's height targets span 1.2–2.4 m), varied muscle, weight
  // (BMI about 16–33), proportions, ethnic mix and breasts, random measure modifiers (girths follow
  // the weight) and limb modifiers (fat, muscle, scale; left and right nearly equal). Deterministic
  // for the generator's state.
  Subject SampleSubject(std::mt19937_64& rng) const;
  // The subject's body in the rest pose. Errors name the bad field or the unreadable target file.
  absl::StatusOr<Body> MakeBody(const Subject& subject) const;
  // Measurements of a rest-pose body: "height" (m, top of the head to the soles), "volume" (m³) and
  // "mass" (kg, at 1000 kg/m³). Empty when the body does not match the loaded mesh.
  std::map<std::string, double> Measure(const Body& body) const;

  // The shipped poses (one per BVH frame), ordered by file name; names "bvh/<file stem>" (or
  // "bvh/<stem>/<frame>" for files with several frames).
  const std::vector<Pose>& BvhPoses() const;
  // A pose of our skeleton (arm raises and swings, walking, crouching, bending and twisting, leg
  // raises, random joint angles within the limits), with params filled; upright, transl 0.
  Pose SamplePose(std::mt19937_64& rng) const;
  // The MakeHuman pose that realizes `params` (body_pose in TemplateSkeleton()'s DOFs,
  // global_orient, transl; betas are ignored): each of our joints' rotation on its driving bone,
  // except that each clavicle takes kShoulderRhythm of its shoulder's rotation (the upper arm the
  // rest), as the shoulder girdle does in a real body.
  absl::StatusOr<Pose> PoseFromParams(const BodyParams& params) const;
  // Linear blend skinning of a rest body by a pose: #V by 3, body frame, metres. The pelvis joint
  // ends at its rest position plus pose.transl. `joints`, when given, receives our joints' posed
  // positions (kNumHumanParts by 3, HumanPart order: the heads of their driving bones).
  absl::StatusOr<Vertices> PoseBody(const Body& body, const Pose& pose,
                                    Vertices* joints = nullptr) const;

 private:
  explicit MakeHumanGenerator(std::unique_ptr<makehuman_internal::Data> data);
  std::unique_ptr<makehuman_internal::Data> data_;
};

// Generates a MakeHuman database (name "makehuman"): the template; a pose set of the template
// subject ("mh_template") in options.pose_count poses, the BVH poses first ("bvh/<stem>", no
// params), then sampled poses ("sampled/000", …, with params), each posed mesh lowered or raised to
// stand on z = 0 (params.transl includes that shift); and a shape set of options.shape_subjects
// sampled subjects ("mh_000", …) in the rest pose (pose "rest"; params: zero body_pose, transl =
// the subject's pelvis joint minus the template's). Every mesh carries its subject's rest
// measurements (Measure). Files are "pose/<name with '/' → '_'>.ply" and "shape/<subject>.ply".
absl::StatusOr<Database> MakeMakeHumanDatabase(const MakeHumanOptions& options);

}  // namespace scape
