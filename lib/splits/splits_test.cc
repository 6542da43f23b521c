#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>

#include "splits/assign.h"
#include "splits/overlap.h"
#include "splits/region.h"
#include "splits/report.h"
#include "splits/scene_info.h"

namespace bev::splits {
namespace {

// prefix + i; `"literal" + std::string` trips GCC 12's false -Wrestrict.
std::string Numbered(std::string prefix, std::uint64_t i) {
  prefix += std::to_string(i);
  return prefix;
}

geom::Ring Rect(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

SceneInfo Scene(std::string name, std::string location, std::vector<geom::Ring> quads,
                std::vector<std::int64_t> class_counts = {}, std::vector<std::string> conditions = {}) {
  return {std::move(name), std::move(location), std::move(quads), std::move(class_counts),
          std::move(conditions)};
}

// A camera looking along world +x from (10, 5): camera x (right) is world -y,
// camera z (forward) is world +x, camera y (down) is world -z.
TEST(CameraGroundQuadTest, ForwardCameraMapsRectangleAheadOfTheCar) {
  geom::Rigid3 world_from_camera = geom::Rigid3::Identity();
  world_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  world_from_camera.translation() = Eigen::Vector3d(10, 5, 1.5);
  const geom::Ring quad = CameraGroundQuad(world_from_camera);
  ASSERT_EQ(quad.size(), 4u);
  EXPECT_NEAR(quad[0].x(), 11, 1e-12);  // (x=-25, z=1): 1 m ahead, 25 m to the left
  EXPECT_NEAR(quad[0].y(), 30, 1e-12);
  EXPECT_NEAR(quad[1].x(), 11, 1e-12);  // (x=25, z=1)
  EXPECT_NEAR(quad[1].y(), -20, 1e-12);
  EXPECT_NEAR(quad[2].x(), 60, 1e-12);  // (x=25, z=50)
  EXPECT_NEAR(quad[2].y(), -20, 1e-12);
  EXPECT_NEAR(Region::UnionOfRings({&quad, 1}).AreaM2(), 50.0 * 49.0, 1e-9);
}

TEST(RegionTest, TwoRectanglesShareTheHandComputedArea) {
  // [0,10]x[0,10] and [6,16]x[4,9] share [6,10]x[4,9] = 4 * 5 m².
  const std::vector<geom::Ring> a = {Rect(0, 0, 10, 10)};
  const std::vector<geom::Ring> b = {Rect(6, 4, 16, 9)};
  const Region ra = Region::UnionOfRings(a);
  const Region rb = Region::UnionOfRings(b);
  EXPECT_NEAR(ra.AreaM2(), 100, 1e-9);
  EXPECT_NEAR(ra.IntersectionAreaM2(rb), 20, 1e-9);
  const std::vector<geom::Ring> both = {a[0], b[0]};
  EXPECT_NEAR(Region::UnionOfRings(both).AreaM2(), 100 + 50 - 20, 1e-9);
  const std::vector<Region> regions = {ra, rb};
  EXPECT_NEAR(Region::UnionOf(regions).AreaM2(), 130, 1e-9);
}

TEST(RegionTest, RotatedSquareCutsATriangle) {
  // The diamond |x| + |y| <= 1 (area 2) meets the unit square in the triangle
  // x, y >= 0, x + y <= 1 (area 1/2). Clockwise on purpose: orientation must not matter.
  const geom::Ring diamond = {{0, 1}, {1, 0}, {0, -1}, {-1, 0}};
  const geom::Ring square = Rect(0, 0, 1, 1);
  const Region d = Region::UnionOfRings({&diamond, 1});
  EXPECT_NEAR(d.AreaM2(), 2, 1e-12);
  EXPECT_NEAR(d.IntersectionAreaM2(Region::UnionOfRings({&square, 1})), 0.5, 1e-12);
}

TEST(RegionTest, DisjointAndDegenerateGiveZero) {
  const geom::Ring a = Rect(0, 0, 1, 1);
  const geom::Ring far = Rect(100, 100, 101, 101);
  const geom::Ring touching = Rect(1, 0, 2, 1);  // shares an edge only
  const geom::Ring line = {{0, 0}, {1, 1}};
  const Region ra = Region::UnionOfRings({&a, 1});
  EXPECT_EQ(ra.IntersectionAreaM2(Region::UnionOfRings({&far, 1})), 0.0);
  EXPECT_NEAR(ra.IntersectionAreaM2(Region::UnionOfRings({&touching, 1})), 0.0, 1e-12);
  EXPECT_TRUE(Region::UnionOfRings({&line, 1}).empty());
  EXPECT_EQ(Region().AreaM2(), 0.0);
  EXPECT_EQ(Region().IntersectionAreaM2(ra), 0.0);
}

// Three scenes along a road, each overlapping the next by 2 m x 10 m, one far
// away, and one with A's coordinates in another city.
std::vector<SceneInfo> ChainScenes() {
  return {Scene("a", "boston", {Rect(0, 0, 6, 10), Rect(4, 0, 10, 10)}),  // [0,10] in two quads
          Scene("b", "boston", {Rect(8, 0, 18, 10)}),
          Scene("c", "boston", {Rect(16, 0, 26, 10)}),
          Scene("d", "boston", {Rect(1000, 0, 1010, 10)}),
          Scene("e", "singapore", {Rect(0, 0, 10, 10)})};
}

TEST(GroupTest, ChainOfOverlapsIsOneGroup) {
  const std::vector<SceneInfo> scenes = ChainScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  EXPECT_NEAR(footprints[0].AreaM2(), 100, 1e-9);  // the two quads' union
  EXPECT_EQ(footprints[0].IntersectionAreaM2(footprints[2]), 0.0);  // a and c never touch
  const std::vector<std::vector<int>> groups = GroupOverlappingScenes(scenes, footprints, 1.0);
  const std::vector<std::vector<int>> expected = {{0, 1, 2}, {3}, {4}};
  EXPECT_EQ(groups, expected);
}

TEST(GroupTest, OverlapBelowToleranceDoesNotConnect) {
  const std::vector<SceneInfo> scenes = ChainScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  // Each shared strip is 20 m².
  const std::vector<std::vector<int>> expected = {{0}, {1}, {2}, {3}, {4}};
  EXPECT_EQ(GroupOverlappingScenes(scenes, footprints, 20.5), expected);
  EXPECT_EQ(GroupOverlappingScenes(scenes, footprints, 19.5).front(), (std::vector<int>{0, 1, 2}));
}

TEST(OverlapTest, ReportsSharedAreaPerLocationAndScene) {
  const std::vector<SceneInfo> scenes = ChainScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  const std::vector<int> train = {0, 3, 4};
  const std::vector<int> val = {1, 2};
  const OverlapReport report = MeasureOverlap(scenes, footprints, train, val, 1.0);
  ASSERT_EQ(report.locations.size(), 2u);  // sorted: boston, singapore (train only)
  EXPECT_EQ(report.locations[1].location, "singapore");
  EXPECT_EQ(report.locations[1].num_val, 0);
  EXPECT_EQ(report.locations[1].overlap_area_m2, 0.0);
  EXPECT_EQ(report.locations[0].location, "boston");
  EXPECT_EQ(report.locations[0].num_train, 2);
  EXPECT_EQ(report.locations[0].num_val, 2);
  EXPECT_NEAR(report.locations[0].train_area_m2, 200, 1e-9);
  EXPECT_NEAR(report.locations[0].val_area_m2, 180, 1e-9);  // b ∪ c = [8,26] x [0,10]
  EXPECT_NEAR(report.overlap_area_m2, 20, 1e-9);            // [8,10] x [0,10]
  EXPECT_NEAR(report.overlap_fraction(), 20.0 / 180.0, 1e-12);
  EXPECT_TRUE(report.ExceedsTolerance());
  ASSERT_EQ(report.overlapping_val_scenes.size(), 1u);
  EXPECT_EQ(report.overlapping_val_scenes[0].name, "b");
  EXPECT_NEAR(report.overlapping_val_scenes[0].shared_area_m2, 20, 1e-9);
  EXPECT_NEAR(report.overlapping_val_scenes[0].area_m2, 100, 1e-9);

  const nlohmann::json json = nlohmann::json::parse(OverlapReportJson(report));
  EXPECT_NEAR(json["overlap_area_m2"].get<double>(), 20, 1e-9);
  EXPECT_EQ(json["overlapping_val_scenes"][0]["name"], "b");
  EXPECT_TRUE(json["exceeds_tolerance"].get<bool>());
}

TEST(OverlapTest, CitiesDoNotOverlapEachOther) {
  const std::vector<SceneInfo> scenes = ChainScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  const std::vector<int> train = {0};  // boston [0,10]^2
  const std::vector<int> val = {4};    // singapore, same coordinates
  const OverlapReport report = MeasureOverlap(scenes, footprints, train, val, 0.0);
  EXPECT_EQ(report.overlap_area_m2, 0.0);
  EXPECT_FALSE(report.ExceedsTolerance());
  EXPECT_TRUE(report.overlapping_val_scenes.empty());
  EXPECT_EQ(report.locations.size(), 2u);
}

// 10 singletons and a 3-scene chain in "north" (13 scenes: f·N = 2.6, best 3
// in val) and 5 singletons in "south" (f·N = 1).
std::vector<SceneInfo> AssignScenes() {
  std::vector<SceneInfo> scenes;
  for (int i = 0; i < 10; ++i)
    scenes.push_back(Scene(Numbered("n", i), "north", {Rect(100.0 * i, 0, 100.0 * i + 10, 10)},
                           {0, 0, 0, 0, 10 + i, i % 3}, i % 4 == 0 ? std::vector<std::string>{"rain"}
                                                                  : std::vector<std::string>{}));
  for (int i = 0; i < 3; ++i)
    scenes.push_back(Scene(Numbered("chain", i), "north",
                           {Rect(5000 + 8.0 * i, 0, 5010 + 8.0 * i, 10)}, {0, 0, 0, 0, 5, 1}));
  for (int i = 0; i < 5; ++i)
    scenes.push_back(Scene(Numbered("s", i), "south", {Rect(100.0 * i, 0, 100.0 * i + 10, 10)},
                           {0, 0, 0, 0, 3 * i, 1}, i == 2 ? std::vector<std::string>{"night"}
                                                          : std::vector<std::string>{}));
  return scenes;
}

TEST(AssignTest, ReachesTargetPerLocationAndKeepsGroupsWhole) {
  const std::vector<SceneInfo> scenes = AssignScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  const std::vector<std::vector<int>> groups = GroupOverlappingScenes(scenes, footprints, 1.0);
  ASSERT_EQ(groups.size(), 16u);  // 15 singletons + the chain
  for (std::uint64_t seed = 0; seed < 8; ++seed) {
    SCOPED_TRACE(Numbered("seed ", seed));
    AssignOptions options;
    options.val_fraction = 0.2;
    options.seed = seed;
    const Assignment assignment = AssignGroups(scenes, groups, options);
    int north_val = 0, south_val = 0;
    for (std::size_t i = 0; i < scenes.size(); ++i)
      (scenes[i].location == "north" ? north_val : south_val) += assignment.is_val[i];
    EXPECT_EQ(north_val, 3);  // |3 - 2.6| is the closest reachable
    EXPECT_EQ(south_val, 1);
    for (const std::vector<int>& group : groups)
      for (const int i : group) EXPECT_EQ(assignment.is_val[i], assignment.is_val[group.front()]);
  }
}

TEST(AssignTest, SameSeedSameSplit) {
  const std::vector<SceneInfo> scenes = AssignScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  const std::vector<std::vector<int>> groups = GroupOverlappingScenes(scenes, footprints, 1.0);
  AssignOptions options;
  options.seed = 42;
  const Assignment first = AssignGroups(scenes, groups, options);
  const Assignment second = AssignGroups(scenes, groups, options);
  EXPECT_EQ(first.is_val, second.is_val);
  EXPECT_EQ(first.objective, second.objective);
}

TEST(AssignTest, ClassBalanceChoosesAmongEqualLocationFits) {
  // One val scene of four (f = 1/4). Car counts 27, 10, 45, 18 of 100: only
  // scene 0 brings val cars near 25 (27 %, the others 10, 45, 18 %).
  const std::vector<SceneInfo> scenes = {
      Scene("w", "x", {Rect(0, 0, 1, 1)}, {27}), Scene("x", "x", {Rect(10, 0, 11, 1)}, {10}),
      Scene("y", "x", {Rect(20, 0, 21, 1)}, {45}), Scene("z", "x", {Rect(30, 0, 31, 1)}, {18})};
  const std::vector<std::vector<int>> groups = {{0}, {1}, {2}, {3}};
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    AssignOptions options;
    options.val_fraction = 0.25;
    options.seed = seed;
    const Assignment assignment = AssignGroups(scenes, groups, options);
    EXPECT_EQ(assignment.is_val, (std::vector<bool>{true, false, false, false})) << "seed " << seed;
    // Location term 0, class term (0.27 - 0.25)², no conditions.
    EXPECT_NEAR(assignment.objective, 0.02 * 0.02, 1e-12);
  }
}

TEST(BalanceTest, CountsPerLocationClassAndCondition) {
  const std::vector<std::string_view> classes = {"drivable", "car", "bus"};
  const std::vector<std::string> words = {"rain", "night"};
  const std::vector<SceneInfo> scenes = {Scene("a", "p", {}, {0, 3, 1}, {"rain"}),
                                         Scene("b", "p", {}, {0, 4}, {"rain", "night"}),
                                         Scene("c", "q", {}, {0, 5, 2})};
  const Balance balance = MeasureBalance(scenes, {false, true, true}, classes, words);
  ASSERT_EQ(balance.locations.size(), 2u);
  EXPECT_EQ(balance.locations[0].name, "p");
  EXPECT_EQ(balance.locations[0].train, 1);
  EXPECT_EQ(balance.locations[0].val, 1);
  EXPECT_EQ(balance.locations[1].val, 1);
  ASSERT_EQ(balance.classes.size(), 2u);  // drivable has no annotation
  EXPECT_EQ(balance.classes[0].name, "car");
  EXPECT_EQ(balance.classes[0].train, 3);
  EXPECT_EQ(balance.classes[0].val, 9);
  EXPECT_DOUBLE_EQ(balance.classes[0].val_fraction(), 0.75);
  EXPECT_EQ(balance.classes[1].name, "bus");
  EXPECT_EQ(balance.classes[1].val, 2);
  ASSERT_EQ(balance.conditions.size(), 2u);
  EXPECT_EQ(balance.conditions[0].train, 1);
  EXPECT_EQ(balance.conditions[0].val, 1);
  EXPECT_EQ(balance.conditions[1].train, 0);
  EXPECT_EQ(balance.conditions[1].val, 1);
}

TEST(ConditionWordsTest, MatchesWholeWordsIgnoringCase) {
  const std::vector<std::string> words = {"rain", "night"};
  EXPECT_EQ(ConditionWordsIn("Night, Rain, peds crossing", words),
            (std::vector<std::string>{"rain", "night"}));
  EXPECT_EQ(ConditionWordsIn("drain cover, nightclub", words), std::vector<std::string>{});
  EXPECT_EQ(ConditionWordsIn("night", words), std::vector<std::string>{"night"});
}

}  // namespace
}  // namespace bev::splits
