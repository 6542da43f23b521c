#include "splits/overlap.h"

#include <algorithm>
#include <map>
#include <numeric>

#include "core/check.h"

namespace bev::splits {
namespace {

// Union-find with path halving; the smaller root wins so roots are stable.
class DisjointSets {
 public:
  explicit DisjointSets(int n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  int Find(int i) {
    while (parent_[i] != i) i = parent_[i] = parent_[parent_[i]];
    return i;
  }
  void Join(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int> parent_;
};

}  // namespace

std::vector<Region> SceneFootprints(std::span<const SceneInfo> scenes) {
  std::vector<Region> footprints;
  footprints.reserve(scenes.size());
  for (const SceneInfo& scene : scenes)
    footprints.push_back(Region::UnionOfRings(scene.ground_quads_world));
  return footprints;
}

OverlapReport MeasureOverlap(std::span<const SceneInfo> scenes, std::span<const Region> footprints,
                             std::span<const int> train, std::span<const int> val,
                             double tolerance_m2) {
  BEV_CHECK(scenes.size() == footprints.size());
  std::map<std::string, std::pair<std::vector<Region>, std::vector<Region>>> by_location;
  std::map<std::string, LocationOverlap> rows;
  for (const int i : train) {
    by_location[scenes[i].location].first.push_back(footprints[i]);
    rows[scenes[i].location].num_train++;
  }
  for (const int i : val) {
    by_location[scenes[i].location].second.push_back(footprints[i]);
    rows[scenes[i].location].num_val++;
  }
  OverlapReport report;
  report.tolerance_m2 = tolerance_m2;
  std::map<std::string, Region> train_union;
  for (auto& [location, halves] : by_location) {
    LocationOverlap& row = rows[location];
    row.location = location;
    const Region train_area = Region::UnionOf(halves.first);
    const Region val_area = Region::UnionOf(halves.second);
    row.train_area_m2 = train_area.AreaM2();
    row.val_area_m2 = val_area.AreaM2();
    row.overlap_area_m2 = train_area.IntersectionAreaM2(val_area);
    report.val_area_m2 += row.val_area_m2;
    report.overlap_area_m2 += row.overlap_area_m2;
    report.locations.push_back(row);
    train_union.emplace(location, train_area);
  }
  for (const int i : val) {
    const double shared = footprints[i].IntersectionAreaM2(train_union.at(scenes[i].location));
    if (shared > 0)
      report.overlapping_val_scenes.push_back(
          {scenes[i].name, scenes[i].location, footprints[i].AreaM2(), shared});
  }
  std::sort(report.overlapping_val_scenes.begin(), report.overlapping_val_scenes.end(),
            [](const ValSceneOverlap& a, const ValSceneOverlap& b) {
              if (a.shared_area_m2 != b.shared_area_m2) return a.shared_area_m2 > b.shared_area_m2;
              return a.name < b.name;
            });
  return report;
}

std::vector<std::vector<int>> GroupOverlappingScenes(std::span<const SceneInfo> scenes,
                                                     std::span<const Region> footprints,
                                                     double tolerance_m2) {
  BEV_CHECK(scenes.size() == footprints.size());
  const int n = static_cast<int>(scenes.size());
  DisjointSets sets(n);
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (scenes[i].location != scenes[j].location) continue;
      // Already connected through others: the exact area cannot change the groups.
      if (sets.Find(i) == sets.Find(j)) continue;
      if (!footprints[i].bounds().Intersects(footprints[j].bounds())) continue;
      if (footprints[i].IntersectionAreaM2(footprints[j]) > tolerance_m2) sets.Join(i, j);
    }
  }
  std::map<int, std::vector<int>> by_root;  // roots are the smallest member
  for (int i = 0; i < n; ++i) by_root[sets.Find(i)].push_back(i);
  std::vector<std::vector<int>> groups;
  groups.reserve(by_root.size());
  for (auto& [root, members] : by_root) groups.push_back(std::move(members));
  return groups;
}

}  // namespace bev::splits
