#include "synth/world.h"

#include <geos_c.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <set>
#include <string>

namespace bev::synth {
namespace {

using geom::Point2;
using geom::Polygon2;
using geom::Ring;

// Independent geometry for the checks: even-odd point-in-polygon and GEOS.
bool InRing(const Ring& ring, const Point2& p) {
  bool inside = false;
  for (std::size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
    if ((ring[i].y() > p.y()) != (ring[j].y() > p.y()) &&
        p.x() < ring[i].x() + (p.y() - ring[i].y()) * (ring[j].x() - ring[i].x()) /
                                  (ring[j].y() - ring[i].y()))
      inside = !inside;
  }
  return inside;
}

bool InPolygon(const Polygon2& polygon, const Point2& p) {
  if (!InRing(polygon.exterior, p)) return false;
  for (const Ring& hole : polygon.holes)
    if (InRing(hole, p)) return false;
  return true;
}

bool OnDrivable(const World& world, const Point2& p) {
  for (const MapFeature& f : world.features)
    if (f.layer == MapLayer::kDrivableArea && f.valid && InPolygon(f.polygon, p)) return true;
  return false;
}

// A reflex vertex: the turn direction disagrees with the ring's orientation.
bool IsNonConvex(const Ring& ring) {
  int left = 0, right = 0;
  for (std::size_t i = 0; i < ring.size(); ++i) {
    const Point2 a = ring[i], b = ring[(i + 1) % ring.size()], c = ring[(i + 2) % ring.size()];
    const double cross = (b - a).x() * (c - b).y() - (b - a).y() * (c - b).x();
    if (cross > 1e-9) ++left;
    if (cross < -1e-9) ++right;
  }
  return left > 0 && right > 0;
}

class GeosTest : public ::testing::Test {
 protected:
  void SetUp() override { ctx_ = GEOS_init_r(); }
  void TearDown() override { GEOS_finish_r(ctx_); }

  GEOSGeometry* Ring(const geom::Ring& ring) {
    GEOSCoordSequence* seq = GEOSCoordSeq_create_r(ctx_, ring.size() + 1, 2);
    for (std::size_t i = 0; i <= ring.size(); ++i)
      GEOSCoordSeq_setXY_r(ctx_, seq, i, ring[i % ring.size()].x(), ring[i % ring.size()].y());
    return GEOSGeom_createLinearRing_r(ctx_, seq);
  }
  GEOSGeometry* Polygon(const Polygon2& p) {
    std::vector<GEOSGeometry*> holes;
    for (const geom::Ring& h : p.holes) holes.push_back(Ring(h));
    return GEOSGeom_createPolygon_r(ctx_, Ring(p.exterior), holes.data(), holes.size());
  }
  bool IsValid(const Polygon2& p) {
    GEOSGeometry* g = Polygon(p);
    const bool valid = GEOSisValid_r(ctx_, g) == 1;
    GEOSGeom_destroy_r(ctx_, g);
    return valid;
  }
  double Area(const Polygon2& p) {
    GEOSGeometry* g = Polygon(p);
    double area = 0;
    GEOSArea_r(ctx_, g, &area);
    GEOSGeom_destroy_r(ctx_, g);
    return area;
  }
  bool Intersects(const Polygon2& a, const Polygon2& b) {
    GEOSGeometry* ga = Polygon(a);
    GEOSGeometry* gb = Polygon(b);
    const bool hit = GEOSIntersects_r(ctx_, ga, gb) == 1;
    GEOSGeom_destroy_r(ctx_, ga);
    GEOSGeom_destroy_r(ctx_, gb);
    return hit;
  }

  GEOSContextHandle_t ctx_ = nullptr;
};

const World& TestWorld(const std::string& location) {
  static const World boston = BuildWorld(LocationOptions("boston-seaport"), 7);
  static const World singapore = BuildWorld(LocationOptions("singapore-onenorth"), 7);
  return location == "boston-seaport" ? boston : singapore;
}

class WorldTest : public GeosTest, public ::testing::WithParamInterface<std::string> {};

TEST_P(WorldTest, ValidFlagsAgreeWithGeosAndEveryLayerHasAnInvalidPolygon) {
  const World& world = TestWorld(GetParam());
  std::set<MapLayer> layers_with_invalid;
  std::set<MapLayer> layers_with_valid;
  for (const MapFeature& f : world.features) {
    EXPECT_EQ(IsValid(f.polygon), f.valid) << MapLayerName(f.layer);
    (f.valid ? layers_with_valid : layers_with_invalid).insert(f.layer);
  }
  for (const MapLayer layer : {MapLayer::kDrivableArea, MapLayer::kPedCrossing, MapLayer::kWalkway,
                               MapLayer::kCarpark}) {
    EXPECT_TRUE(layers_with_valid.count(layer)) << MapLayerName(layer);
    EXPECT_TRUE(layers_with_invalid.count(layer)) << MapLayerName(layer);
  }
}

TEST_P(WorldTest, DrivableAreaIsNonConvexWithHolesAndRealisticCoordinates) {
  const World& world = TestWorld(GetParam());
  int polygons = 0, with_holes = 0, non_convex = 0;
  double area = 0;
  for (const MapFeature& f : world.features) {
    if (f.layer != MapLayer::kDrivableArea || !f.valid) continue;
    ++polygons;
    with_holes += f.polygon.holes.empty() ? 0 : 1;
    non_convex += IsNonConvex(f.polygon.exterior) ? 1 : 0;
    area += Area(f.polygon);
  }
  EXPECT_GE(polygons, 4);  // the 2 x 2 tiling
  EXPECT_GE(with_holes, 1);
  EXPECT_GE(non_convex, 1);
  // Roads of 14 m over a 6 x 6 (or 6 x 7) grid of ~105-110 m: the drivable
  // area is a few hundred thousand square metres, far less than the whole city.
  const double extent = (world.max_m - world.min_m).prod();
  EXPECT_GT(area, 0.1 * extent);
  EXPECT_LT(area, 0.5 * extent);
  EXPECT_GT(world.min_m.minCoeff(), 100.0);
  EXPECT_LT(world.max_m.maxCoeff(), 2000.0);
}

TEST_P(WorldTest, WalkwaysAndCarparksAreNonConvexAndBuildingsStayOffRoads) {
  const World& world = TestWorld(GetParam());
  bool walkway_non_convex = false, carpark_non_convex = false;
  for (const MapFeature& f : world.features) {
    if (!f.valid) continue;
    if (f.layer == MapLayer::kWalkway)
      walkway_non_convex |= IsNonConvex(f.polygon.exterior) || !f.polygon.holes.empty();
    if (f.layer == MapLayer::kCarpark) carpark_non_convex |= IsNonConvex(f.polygon.exterior);
  }
  EXPECT_TRUE(walkway_non_convex);
  EXPECT_TRUE(carpark_non_convex);
  ASSERT_GE(world.buildings.size(), 50u);
  for (const Building& b : world.buildings) {
    EXPECT_GT(b.height_m, 4.0);
    const Polygon2 footprint{b.footprint, {}};
    EXPECT_TRUE(IsValid(footprint));
    for (const MapFeature& f : world.features) {
      if (f.valid && (f.layer == MapLayer::kDrivableArea || f.layer == MapLayer::kWalkway)) {
        EXPECT_FALSE(Intersects(footprint, f.polygon));
      }
    }
  }
}

TEST_P(WorldTest, EgoFootprintStaysOnDrivableAreaAlongTheWholePath) {
  const World& world = TestWorld(GetParam());
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const EgoPath path = PlanEgoPath(world, EgoPathOptions{}, seed);
    ASSERT_GE(path.length_m, EgoPathOptions{}.min_length_m);
    bool turned = false;
    for (const PathSegment& seg : path.segments) turned |= seg.curvature_per_m != 0.0;
    for (double s = 0; s <= path.length_m; s += 0.5) {
      const Pose2 pose = PoseAtDistance(path, s);
      const Point2 f(std::cos(pose.yaw_rad), std::sin(pose.yaw_rad)), l(-f.y(), f.x());
      const Point2 c(pose.x_m, pose.y_m);
      // A 4.6 x 1.9 m car around the ego origin.
      const std::array<Point2, 4> corners = {c + 2.3 * f + 0.95 * l, c + 2.3 * f - 0.95 * l,
                                             c - 2.3 * f + 0.95 * l, c - 2.3 * f - 0.95 * l};
      for (const Point2& corner : corners)
        ASSERT_TRUE(OnDrivable(world, corner)) << "seed " << seed << " s " << s;
    }
    SCOPED_TRACE("seed " + std::to_string(seed));
    EXPECT_TRUE(turned || path.segments.size() == 1);
  }
}

TEST(EgoPathTest, PoseIsContinuousAndArcLengthIsDistanceTravelled) {
  const World& world = TestWorld("boston-seaport");
  const EgoPath path = PlanEgoPath(world, EgoPathOptions{}, 3);
  double travelled = 0;
  Pose2 prev = PoseAtDistance(path, 0);
  constexpr double kStep = 0.05;
  for (double s = kStep; s <= path.length_m; s += kStep) {
    const Pose2 pose = PoseAtDistance(path, s);
    const double step = std::hypot(pose.x_m - prev.x_m, pose.y_m - prev.y_m);
    // A chord of an arc of radius 6 m is shorter than the arc by < 1e-5 m here.
    EXPECT_NEAR(step, kStep, 1e-5);
    EXPECT_LT(std::abs(std::remainder(pose.yaw_rad - prev.yaw_rad, 2 * std::numbers::pi)),
              kStep / 6.0 + 1e-9);
    travelled += step;
    prev = pose;
  }
  EXPECT_NEAR(travelled, std::floor(path.length_m / kStep) * kStep, 1e-3);
  // Time parametrisation: 8 m/s.
  const Pose2 at_2s = EgoPoseAt(path, 2.0), at_16m = PoseAtDistance(path, 16.0);
  EXPECT_DOUBLE_EQ(at_2s.x_m, at_16m.x_m);
  EXPECT_DOUBLE_EQ(at_2s.y_m, at_16m.y_m);
}

TEST(EgoPathTest, DrivesOnTheRightInBostonAndOnTheLeftInSingapore) {
  for (const std::string location : {"boston-seaport", "singapore-onenorth"}) {
    const World& world = TestWorld(location);
    const EgoPath path = PlanEgoPath(world, EgoPathOptions{}, 5);
    // Halfway along the first edge: the road centreline is the segment between
    // the first two junctions; the ego is 3.5 m to its right (or left).
    const Point2 a = world.junctions[path.route[0]], b = world.junctions[path.route[1]];
    const Point2 d = (b - a).normalized();
    const double s = 0.5 * (b - a).norm();
    const Pose2 pose = PoseAtDistance(path, s);
    const Point2 rel = Point2(pose.x_m, pose.y_m) - a;
    const double left_of_centre = d.x() * rel.y() - d.y() * rel.x();
    EXPECT_NEAR(left_of_centre, location == "boston-seaport" ? -3.5 : 3.5, 1e-9) << location;
    EXPECT_NEAR(pose.yaw_rad, std::atan2(d.y(), d.x()), 1e-12);
  }
}

bool FootprintsOverlap(const Box3& a, const Box3& b) {
  // Separating-axis test of two rectangles (independent of the placement code).
  auto corners = [](const Box3& box) {
    const Point2 f(std::cos(box.yaw_rad), std::sin(box.yaw_rad)), l(-f.y(), f.x());
    const Point2 c(box.center_world.x(), box.center_world.y());
    const double hl = 0.5 * box.length_m, hw = 0.5 * box.width_m;
    return std::array<Point2, 4>{c + hl * f + hw * l, c + hl * f - hw * l, c - hl * f - hw * l,
                                 c - hl * f + hw * l};
  };
  const auto ca = corners(a), cb = corners(b);
  for (const auto* poly : {&ca, &cb})
    for (int i = 0; i < 4; ++i) {
      const Point2 e = (*poly)[(i + 1) % 4] - (*poly)[i];
      const Point2 axis(-e.y(), e.x());
      double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
      for (const Point2& p : ca) amin = std::min(amin, axis.dot(p)), amax = std::max(amax, axis.dot(p));
      for (const Point2& p : cb) bmin = std::min(bmin, axis.dot(p)), bmax = std::max(bmax, axis.dot(p));
      if (amax < bmin || bmax < amin) return false;
    }
  return true;
}

TEST_P(WorldTest, ObjectsCoverEveryKindNeverOverlapAndKeepClearOfTheEgo) {
  const World& world = TestWorld(GetParam());
  EgoPathOptions path_options;
  path_options.min_length_m = 600;
  const EgoPath path = PlanEgoPath(world, path_options, 11);
  ObjectOptions options;
  options.duration_s = 20;
  const std::vector<Object> objects = PlaceObjects(world, path, options, 11);
  std::set<ObjectKind> kinds;
  int moving = 0;
  for (const Object& o : objects) kinds.insert(o.kind), moving += o.moving() ? 1 : 0;
  EXPECT_EQ(kinds.size(), static_cast<std::size_t>(kNumObjectKinds));
  EXPECT_GE(moving, 2);
  const Box3 ego_shape{Eigen::Vector3d::Zero(), 0, 4.6, 1.9, 1.6};
  for (double t = 0; t <= options.duration_s; t += 0.25) {
    const std::vector<Box3> boxes = BoxesAt(objects, t);
    const Pose2 ego = EgoPoseAt(path, t);
    Box3 ego_box = ego_shape;
    ego_box.center_world = Eigen::Vector3d(ego.x_m, ego.y_m, 0.8);
    ego_box.yaw_rad = ego.yaw_rad;
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      EXPECT_DOUBLE_EQ(boxes[i].center_world.z(), 0.5 * boxes[i].height_m);
      EXPECT_FALSE(FootprintsOverlap(boxes[i], ego_box)) << "object " << i << " t " << t;
      for (std::size_t j = i + 1; j < boxes.size(); ++j)
        EXPECT_FALSE(FootprintsOverlap(boxes[i], boxes[j])) << i << " " << j << " t " << t;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Locations, WorldTest,
                         ::testing::Values("boston-seaport", "singapore-onenorth"),
                         [](const auto& info) {
                           std::string name = info.param;
                           std::erase(name, '-');
                           return name;
                         });

TEST(ObjectKindTest, MapsOntoEveryNuScenesCategoryAndArgoverseClass) {
  const std::set<std::string> nuscenes = {
      "vehicle.car", "vehicle.truck", "vehicle.bus.rigid", "vehicle.bus.bendy", "vehicle.trailer",
      "vehicle.construction", "human.pedestrian.adult", "human.pedestrian.child",
      "human.pedestrian.construction_worker", "human.pedestrian.police_officer",
      "vehicle.motorcycle", "vehicle.bicycle", "movable_object.trafficcone",
      "movable_object.barrier", "animal", "movable_object.debris",
      "movable_object.pushable_pullable", "static_object.bicycle_rack", "vehicle.emergency.police",
      "vehicle.emergency.ambulance", "human.pedestrian.stroller", "human.pedestrian.wheelchair",
      "human.pedestrian.personal_mobility"};
  const std::set<std::string> argoverse = {
      "VEHICLE", "PEDESTRIAN", "LARGE_VEHICLE", "BICYCLE", "BICYCLIST", "BUS", "TRAILER",
      "MOTORCYCLIST", "MOPED", "MOTORCYCLE", "EMERGENCY_VEHICLE", "ON_ROAD_OBSTACLE",
      "OTHER_MOVER", "STROLLER", "ANIMAL"};
  std::set<std::string> got_nuscenes, got_argoverse;
  for (const ObjectKind kind : AllObjectKinds()) {
    got_nuscenes.insert(std::string(NuScenesCategory(kind)));
    got_argoverse.insert(std::string(ArgoverseClass(kind)));
    const Eigen::Vector3d size = NominalSizeLwh(kind);
    EXPECT_GT(size.minCoeff(), 0.2);
  }
  EXPECT_EQ(got_nuscenes, nuscenes);
  EXPECT_EQ(got_argoverse, argoverse);
  EXPECT_EQ(AllObjectKinds().size(), static_cast<std::size_t>(kNumObjectKinds));
}

TEST(BuildWorldTest, ArgoverseCitiesBuildAndAreDrivable) {
  for (const std::string city : {"MIA", "PIT"}) {
    const World world = BuildWorld(LocationOptions(city), 3);
    EXPECT_EQ(world.options.location, city);
    EXPECT_FALSE(world.options.drive_on_left);
    const EgoPath path = PlanEgoPath(world, EgoPathOptions{}, 3);
    for (double s = 0; s <= path.length_m; s += 1.0) {
      const Pose2 pose = PoseAtDistance(path, s);
      ASSERT_TRUE(OnDrivable(world, Point2(pose.x_m, pose.y_m))) << city << " s " << s;
    }
  }
  // Different cities lie in different places.
  EXPECT_NE(LocationOptions("MIA").origin_m, LocationOptions("PIT").origin_m);
}

TEST(BuildWorldTest, SameSeedSameWorldOtherSeedOtherWorld) {
  const World a = BuildWorld(LocationOptions("boston-seaport"), 99);
  const World b = BuildWorld(LocationOptions("boston-seaport"), 99);
  const World c = BuildWorld(LocationOptions("boston-seaport"), 100);
  ASSERT_EQ(a.features.size(), b.features.size());
  for (std::size_t i = 0; i < a.features.size(); ++i) {
    ASSERT_EQ(a.features[i].polygon.exterior, b.features[i].polygon.exterior);
    ASSERT_EQ(a.features[i].polygon.holes, b.features[i].polygon.holes);
  }
  ASSERT_EQ(a.buildings.size(), b.buildings.size());
  for (std::size_t i = 0; i < a.buildings.size(); ++i) {
    EXPECT_EQ(a.buildings[i].footprint, b.buildings[i].footprint);
    EXPECT_EQ(a.buildings[i].height_m, b.buildings[i].height_m);
  }
  bool differs = a.buildings.size() != c.buildings.size() || a.features.size() != c.features.size();
  for (std::size_t i = 0; !differs && i < a.buildings.size(); ++i)
    differs = a.buildings[i].height_m != c.buildings[i].height_m;
  EXPECT_TRUE(differs);
}

}  // namespace
}  // namespace bev::synth
