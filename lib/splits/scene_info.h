#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "geom/polygon.h"

namespace bev::splits {

// What the split tools need to know about one scene (nuScenes) or log
// (Argoverse), filled by the tool from the dataset readers. Nothing here
// depends on a dataset.
struct SceneInfo {
  std::string name;      // scene-0061, or an Argoverse log id
  std::string location;  // nuScenes log location, Argoverse city; overlap is only within one
  // The camera grids of the scene (CameraGroundQuad) in the location's world
  // frame; the scene's footprint is their union.
  std::vector<geom::Ring> ground_quads_world;
  // Annotations per class index of the dataset's ClassList (unmapped ones not
  // counted); any length, missing entries are zero.
  std::vector<std::int64_t> class_counts;
  // The condition words (ConditionWordsIn) its description contains.
  std::vector<std::string> conditions;
};

// The weather/time words split balancing tracks by default.
inline const std::vector<std::string>& DefaultConditionWords() {
  static const std::vector<std::string> words = {"rain", "night"};
  return words;
}

// Those of `words` (lowercase) that occur in `description` as whole words,
// case-insensitively ("Night, rain" has both; "drain" has no "rain"), in the
// order of `words`.
std::vector<std::string> ConditionWordsIn(std::string_view description,
                                          std::span<const std::string> words);

}  // namespace bev::splits
