#pragma once

#include <span>
#include <string>
#include <vector>

#include "splits/region.h"
#include "splits/scene_info.h"

namespace bev::splits {

// Each scene's footprint: the union of its ground quads. Index-aligned with `scenes`.
std::vector<Region> SceneFootprints(std::span<const SceneInfo> scenes);

struct LocationOverlap {
  std::string location;
  int num_train = 0;
  int num_val = 0;
  double train_area_m2 = 0;    // area of the union of the train footprints
  double val_area_m2 = 0;      // area of the union of the val footprints
  double overlap_area_m2 = 0;  // area of (train union) ∩ (val union)
};

struct ValSceneOverlap {
  std::string name;
  std::string location;
  double area_m2 = 0;         // the scene's footprint
  double shared_area_m2 = 0;  // footprint ∩ train union of its location
};

struct OverlapReport {
  double tolerance_m2 = 0;
  std::vector<LocationOverlap> locations;  // sorted by location name
  // Val scenes sharing any area (> 0 m²) with train, most shared first, then by name.
  std::vector<ValSceneOverlap> overlapping_val_scenes;
  double val_area_m2 = 0;      // sum over locations
  double overlap_area_m2 = 0;  // sum over locations

  // Overlap as a fraction of the val area (0 when there is no val area).
  double overlap_fraction() const { return val_area_m2 > 0 ? overlap_area_m2 / val_area_m2 : 0; }
  bool ExceedsTolerance() const { return overlap_area_m2 > tolerance_m2; }
};

// How much of the val ground area train also covers, per location (footprints
// of different locations never overlap: their world frames differ). `train`
// and `val` index into `scenes` / `footprints` (index-aligned).
OverlapReport MeasureOverlap(std::span<const SceneInfo> scenes, std::span<const Region> footprints,
                             std::span<const int> train, std::span<const int> val,
                             double tolerance_m2);

// Groups of scenes that must share a split half: scenes of one location whose
// footprints intersect in more than `tolerance_m2` are connected, and a group
// is a connected component (so a chain A-B-C is one group even when A and C
// do not touch). Each group is sorted; groups are ordered by their first scene.
std::vector<std::vector<int>> GroupOverlappingScenes(std::span<const SceneInfo> scenes,
                                                     std::span<const Region> footprints,
                                                     double tolerance_m2);

}  // namespace bev::splits
