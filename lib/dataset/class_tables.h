#pragma once

#include <array>
#include <span>
#include <string_view>

namespace bev::dataset {

// The classes each dataset's reader assigns to annotations (scene::Box::class_index,
// for statistics such as split balancing), in the order of the paper's label
// layers (label-semantics.md). Labels do not use these: they map categories
// through a layer set (labels/layer_set.h, layersets/*.json).
struct ClassList {
  std::string_view dataset;  // "nuscenes" | "argoverse"
  std::span<const std::string_view> names;
  int num_classes() const { return static_cast<int>(names.size()); }
  int invalid_bit() const { return num_classes(); }
  // Index of `name`, or -1.
  int IndexOf(std::string_view name) const {
    for (int i = 0; i < num_classes(); ++i)
      if (names[i] == name) return i;
    return -1;
  }
};

inline constexpr std::array<std::string_view, 14> kNuScenesClassNames = {
    "drivable_area", "ped_crossing", "walkway",    "carpark",      "car",
    "truck",         "bus",          "trailer",    "construction_vehicle",
    "pedestrian",    "motorcycle",   "bicycle",    "traffic_cone", "barrier"};

inline constexpr std::array<std::string_view, 8> kArgoverseClassNames = {
    "drivable_area", "vehicle", "pedestrian", "large_vehicle",
    "bicycle",       "bus",     "trailer",    "motorcycle"};

inline constexpr ClassList kNuScenesClasses{"nuscenes", kNuScenesClassNames};
inline constexpr ClassList kArgoverseClasses{"argoverse", kArgoverseClassNames};

}  // namespace bev::dataset
