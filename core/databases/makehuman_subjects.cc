#include "core/databases/makehuman_subjects.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/databases/makehuman_random.h"
#include "core/util/status_macros.h"

namespace scape {

double MakeHumanAgeYears(double age_value) {
  const double a = std::clamp(age_value, 0.0, 1.0);
  return a < 0.5 ? 1.0 + 48.0 * a : 25.0 + 130.0 * (a - 0.5);
}

double MakeHumanAgeValue(double years) {
  const double a = years < 25.0 ? (years - 1.0) / 48.0 : 0.5 + (years - 25.0) / 130.0;
  return std::clamp(a, 0.0, 1.0);
}

namespace makehuman_internal {
namespace {

namespace fs = std::filesystem;

// Linear interpolation weights of a value in [0, 1] between min (0), average (0.5) and max (1).
std::array<double, 3> MinAverageMax(double v) {
  if (v < 0.5) return {1.0 - 2.0 * v, 2.0 * v, 0.0};
  return {0.0, 2.0 - 2.0 * v, 2.0 * v - 1.0};
}

// Weights of baby (1 year), child (10), young (25) and old (90 years) for MakeHuman's age value.
std::array<double, 4> AgeWeights(double a) {
  if (a < 0.1875) return {1.0 - a / 0.1875, a / 0.1875, 0.0, 0.0};
  if (a < 0.5) {
    const double child = (0.5 - a) / (0.5 - 0.1875);
    return {0.0, child, 1.0 - child, 0.0};
  }
  return {0.0, 0.0, 2.0 - 2.0 * a, 2.0 * a - 1.0};
}

}  // namespace

absl::StatusOr<std::vector<WeightedTarget>> SubjectTargets(const MakeHumanSubject& subject,
                                                           const Modifiers& modifiers,
                                                           const std::string& data_dir) {
  // Validate.
  const std::pair<const char*, double> unit[] = {
      {"gender", subject.gender},           {"age", subject.age},
      {"muscle", subject.muscle},           {"weight", subject.weight},
      {"height", subject.height},           {"proportions", subject.proportions},
      {"breast_size", subject.breast_size}, {"breast_firmness", subject.breast_firmness}};
  for (const auto& [name, v] : unit) {
    if (!(v >= 0.0 && v <= 1.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("MakeHuman subject: ", name, " = ", v, " is not in [0, 1]"));
    }
  }
  const double race[3] = {subject.african, subject.asian, subject.caucasian};
  const char* const race_names[3] = {"african", "asian", "caucasian"};
  double race_sum = 0;
  for (int r = 0; r < 3; ++r) {
    if (!(race[r] >= 0.0) || !std::isfinite(race[r])) {
      return absl::InvalidArgumentError(absl::StrCat("MakeHuman subject: ", race_names[r], " = ",
                                                     race[r], " must be finite and >= 0"));
    }
    race_sum += race[r];
  }
  if (race_sum <= 0) {
    return absl::InvalidArgumentError(
        "MakeHuman subject: african + asian + caucasian must be positive");
  }

  // Weighted targets. The race, universal and height targets exist for every combination; the
  // others may be missing (e.g. no baby proportions, no average cup with average firmness).
  std::vector<WeightedTarget> targets;
  const char* const genders[2] = {"female", "male"};
  const double gender_w[2] = {1.0 - subject.gender, subject.gender};
  const char* const ages[4] = {"baby", "child", "young", "old"};
  const std::array<double, 4> age_w = AgeWeights(subject.age);
  const char* const levels[3] = {"min", "average", "max"};
  const std::array<double, 3> muscle_w = MinAverageMax(subject.muscle);
  const std::array<double, 3> weight_w = MinAverageMax(subject.weight);
  const std::array<double, 3> cup_w = MinAverageMax(subject.breast_size);
  const std::array<double, 3> firm_w = MinAverageMax(subject.breast_firmness);
  const double height_w[2] = {std::max(0.0, 1.0 - 2.0 * subject.height),
                              std::max(0.0, 2.0 * subject.height - 1.0)};
  const char* const heights[2] = {"minheight", "maxheight"};
  const double prop_w[2] = {std::max(0.0, 1.0 - 2.0 * subject.proportions),
                            std::max(0.0, 2.0 * subject.proportions - 1.0)};
  const char* const props[2] = {"uncommonproportions", "idealproportions"};
  for (int g = 0; g < 2; ++g) {
    for (int a = 0; a < 4; ++a) {
      const double ga = gender_w[g] * age_w[a];
      if (ga <= 0) continue;
      for (int r = 0; r < 3; ++r) {
        targets.push_back(
            {absl::StrCat("macrodetails/", race_names[r], "-", genders[g], "-", ages[a], ".target"),
             ga * race[r] / race_sum, false});
      }
      for (int m = 0; m < 3; ++m) {
        for (int w = 0; w < 3; ++w) {
          const double gamw = ga * muscle_w[m] * weight_w[w];
          if (gamw <= 0) continue;
          const std::string combo = absl::StrCat(genders[g], "-", ages[a], "-", levels[m],
                                                 "muscle-", levels[w], "weight");
          targets.push_back(
              {absl::StrCat("macrodetails/universal-", combo, ".target"), gamw, false});
          for (int h = 0; h < 2; ++h) {
            targets.push_back(
                {absl::StrCat("macrodetails/height/", combo, "-", heights[h], ".target"),
                 gamw * height_w[h], false});
            targets.push_back(
                {absl::StrCat("macrodetails/proportions/", combo, "-", props[h], ".target"),
                 gamw * prop_w[h], true});
          }
          if (g == 1) continue;  // breast targets are female only
          for (int c = 0; c < 3; ++c) {
            for (int f = 0; f < 3; ++f) {
              targets.push_back({absl::StrCat("breast/", combo, "-", levels[c], "cup-", levels[f],
                                              "firmness.target"),
                                 gamw * cup_w[c] * firm_w[f], true});
            }
          }
        }
      }
    }
  }
  for (const auto& [name, value] : subject.modifiers) {
    const auto it = modifiers.index.find(name);
    if (it == modifiers.index.end()) {
      return absl::InvalidArgumentError(absl::StrCat("MakeHuman subject: modifiers[\"", name,
                                                     "\"]: no such modifier in ", data_dir));
    }
    const ModifierDef& m = modifiers.list[it->second];
    const double lo = m.minus.empty() ? 0.0 : -1.0;
    if (!(value >= lo && value <= 1.0)) {
      return absl::InvalidArgumentError(absl::StrCat("MakeHuman subject: modifiers[\"", name,
                                                     "\"] = ", value, " is not in [", lo, ", 1]"));
    }
    if (value > 0) targets.push_back({m.plus, value, false});
    if (value < 0) targets.push_back({m.minus, -value, false});
  }
  return targets;
}

SubjectMorpher::SubjectMorpher(std::string data_dir, Vertices base, int num_body,
                               Modifiers modifiers)
    : data_dir_(std::move(data_dir)),
      base_(std::move(base)),
      num_body_(num_body),
      modifiers_(std::move(modifiers)) {}

absl::StatusOr<std::shared_ptr<const Target>> SubjectMorpher::GetTarget(const std::string& relative,
                                                                        bool optional) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto it = cache_.find(relative); it != cache_.end()) {
    if (it->second == nullptr && !optional) {
      return absl::NotFoundError(
          absl::StrCat(data_dir_, "/targets/", relative, ": target file not found"));
    }
    return it->second;
  }
  const std::string path = absl::StrCat(data_dir_, "/targets/", relative);
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    if (!optional) return absl::NotFoundError(absl::StrCat(path, ": target file not found"));
    cache_[relative] = nullptr;
    return std::shared_ptr<const Target>();
  }
  SCAPE_ASSIGN_OR_RETURN(Target t, ReadTarget(path, NumVertices()));
  auto shared = std::make_shared<const Target>(std::move(t));
  cache_[relative] = shared;
  return shared;
}

absl::StatusOr<Vertices> SubjectMorpher::Morph(const MakeHumanSubject& subject) const {
  SCAPE_ASSIGN_OR_RETURN(const std::vector<WeightedTarget> targets,
                         SubjectTargets(subject, modifiers_, data_dir_));
  Vertices v = base_;
  for (const WeightedTarget& target : targets) {
    if (target.weight < 1e-9) continue;
    SCAPE_ASSIGN_OR_RETURN(const std::shared_ptr<const Target> t,
                           GetTarget(target.file, target.optional));
    if (t == nullptr) continue;
    const double w = target.weight;
    const int n = static_cast<int>(t->index.size());
    for (int k = 0; k < n; ++k) {
      double* row = v.row(t->index[k]).data();
      const float* delta = &t->delta[3 * static_cast<size_t>(k)];
      row[0] += w * delta[0];
      row[1] += w * delta[1];
      row[2] += w * delta[2];
    }
  }
  return v;
}

absl::StatusOr<double> SubjectMorpher::Stature(const MakeHumanSubject& subject) const {
  SCAPE_ASSIGN_OR_RETURN(const Vertices v, Morph(subject));
  const auto up = v.topRows(num_body_).col(1);
  return kMetresPerUnit * (up.maxCoeff() - up.minCoeff());
}

MakeHumanSubject SubjectMorpher::Sample(std::mt19937_64& rng) const {
  MakeHumanSubject s;
  const bool male = Uniform01(rng) < 0.5;
  const double androgyny = 0.1 * Uniform01(rng);
  s.gender = male ? 1.0 - androgyny : androgyny;
  s.age = MakeHumanAgeValue(Uniform(rng, 18.0, 70.0));
  s.muscle = ClampedNormal(rng, 0.5, 0.15, 0.1, 0.9);
  s.weight = ClampedNormal(rng, 0.62, 0.18, 0.4, 1.0);
  // Stature from an adult population (solved for below): MakeHuman's height targets span about
  // 1.2 to 2.4 m, and its age blend makes young adults short.
  const double stature = male ? ClampedNormal(rng, 1.765, 0.07, 1.55, 2.00)
                              : ClampedNormal(rng, 1.635, 0.065, 1.45, 1.88);
  s.proportions = ClampedNormal(rng, 0.5, 0.2, 0.0, 1.0);
  // Ethnic mix: a flat Dirichlet.
  double e[3], sum = 0;
  for (double& x : e) sum += (x = -std::log(1.0 - Uniform01(rng)));
  s.african = e[0] / sum;
  s.asian = e[1] / sum;
  s.caucasian = e[2] / sum;
  s.breast_size = ClampedNormal(rng, 0.5, 0.15, 0.1, 0.9);
  s.breast_firmness = ClampedNormal(rng, 0.5, 0.15, 0.1, 0.9);
  // Measure modifiers independently; limb sizes shared by left and right with a small asymmetry.
  static const char* const kLimbKinds[] = {"-fat",         "-muscle",     "-scale-depth",
                                           "-scale-horiz", "-scale-vert", "hand-scale",
                                           "foot-scale",   "legs-height"};
  std::map<std::string, double> shared;
  const double fat = 2.0 * (s.weight - 0.5);      // in [−0.2, 1]
  for (const ModifierDef& m : modifiers_.list) {  // a fixed order: the modifier files'
    if (m.minus.empty()) continue;
    if (m.group == "measure") {
      // Girths follow the weight (MakeHuman's weight targets alone span only ~10 kg).
      const double girth = absl::StrContains(m.base, "-circ") ? 0.6 * fat : 0.0;
      s.modifiers[m.name] = ClampedNormal(rng, girth, 0.2, -0.8, 0.8);
    } else if (m.group == "armslegs") {
      bool limb = false;
      for (const char* kind : kLimbKinds) limb = limb || absl::StrContains(m.base, kind);
      if (!limb || absl::StrContains(m.base, "fingers")) continue;
      std::string key = m.name;
      if (absl::StartsWith(m.base, "l-") || absl::StartsWith(m.base, "r-")) {
        key = m.base.substr(2);
      }
      auto it = shared.find(key);
      if (it == shared.end()) {
        const double mean = absl::StrContains(m.base, "-fat") ? 0.5 * fat : 0.0;
        it = shared.emplace(key, mean + 0.2 * Normal(rng)).first;
      }
      s.modifiers[m.name] = std::clamp(it->second + 0.03 * Normal(rng), -0.7, 0.7);
    }
  }
  // The height value that gives the stature: the mesh is linear in it on [0, 0.5] and [0.5, 1].
  // On a data error the default stays; MakeBody reports the error.
  MakeHumanSubject probe = s;
  probe.height = 0.5;
  const absl::StatusOr<double> mid = Stature(probe);
  probe.height = stature >= (mid.ok() ? *mid : 0.0) ? 1.0 : 0.0;
  const absl::StatusOr<double> end = Stature(probe);
  s.height = 0.5;
  if (mid.ok() && end.ok() && std::abs(*end - *mid) > 1e-6) {
    s.height = std::clamp(0.5 + (probe.height - 0.5) * (stature - *mid) / (*end - *mid), 0.0, 1.0);
  }
  return s;
}

}  // namespace makehuman_internal
}  // namespace scape
