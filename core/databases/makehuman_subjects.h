#pragma once

// MakeHuman subjects: a subject's modifier values turned into weighted targets and applied to the
// base mesh (the rules are in core/databases/makehuman.h, "Subjects"), and subjects sampled from an
// adult population. Internal to the MakeHuman importer.

#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/databases/makehuman.h"
#include "core/databases/makehuman_files.h"
#include "core/geometry/mesh.h"

namespace scape::makehuman_internal {

// One target file (relative to targets/) and its weight in a subject's mesh.
struct WeightedTarget {
  std::string file;
  double weight = 0;
  bool optional = false;  // a missing file adds nothing instead of failing
};

// The targets of a subject's macro modifiers (race, gender, age, muscle, weight, height,
// proportions, breasts) and of its other modifiers, in the order they are applied. InvalidArgument
// names a value out of its range or a modifier `modifiers` lacks (`data_dir` names the folder).
absl::StatusOr<std::vector<WeightedTarget>> SubjectTargets(const MakeHumanSubject& subject,
                                                           const Modifiers& modifiers,
                                                           const std::string& data_dir);

// MakeHuman's base mesh and modifiers: subjects' meshes and subjects sampled from a population.
// Every method is const and thread-safe: target files are parsed on first use and cached.
class SubjectMorpher {
 public:
  // `base` holds every vertex of base.obj (MakeHuman frame, decimetres), the body's first
  // `num_body`; targets are read from `data_dir`/targets/.
  SubjectMorpher(std::string data_dir, Vertices base, int num_body, Modifiers modifiers);

  // The subject's base mesh: every vertex (body, helpers, joint cubes) plus its weighted targets,
  // #V by 3, MakeHuman frame and units. Errors name the bad field or the unreadable target file.
  absl::StatusOr<Vertices> Morph(const MakeHumanSubject& subject) const;
  // The subject's stature: the vertical extent of its body, metres.
  absl::StatusOr<double> Stature(const MakeHumanSubject& subject) const;
  // MakeHumanGenerator::SampleSubject's population (core/databases/makehuman.h).
  MakeHumanSubject Sample(std::mt19937_64& rng) const;

  const Modifiers& modifiers() const { return modifiers_; }
  int NumVertices() const { return static_cast<int>(base_.rows()); }

 private:
  // The target at `relative` (under targets/), parsed once; nullptr when the file does not exist
  // and `optional`.
  absl::StatusOr<std::shared_ptr<const Target>> GetTarget(const std::string& relative,
                                                          bool optional) const;

  std::string data_dir_;
  Vertices base_;
  int num_body_ = 0;
  Modifiers modifiers_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, std::shared_ptr<const Target>> cache_;
};

}  // namespace scape::makehuman_internal
