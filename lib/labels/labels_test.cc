#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "labels/label_view.h"

namespace bev::labels {
namespace {

using geom::Point2;
using geom::Polygon2;
using geom::Ring;

constexpr int kDrivable = 0, kWalkway = 2, kCar = 4, kPedestrian = 9;
constexpr int kInvalidBit = 14;  // nuScenes: 14 classes
constexpr std::uint16_t kClassBits = (1u << kInvalidBit) - 1;

// A 10 m x 10 m grid of 0.5 m cells: camera x in [-5, 5), z in [1, 11).
const GridSpec kGrid{.x_min_m = -5, .z_min_m = 1, .resolution_m = 0.5, .rows = 20, .cols = 20};

// The paper's nuScenes layers, as layersets/nuscenes-pon.json has them (that
// file itself is checked by the pipeline tests): layer k takes the map layer
// or box category kSourceOf[k].
constexpr const char* kSourceOf[14] = {
    "drivable_area",     "ped_crossing", "walkway",        "carpark_area",
    "vehicle.car",       "vehicle.truck", "vehicle.bus.rigid", "vehicle.trailer",
    "vehicle.construction", "human.pedestrian.adult", "vehicle.motorcycle", "vehicle.bicycle",
    "movable_object.trafficcone", "movable_object.barrier"};

LayerSet PaperLayers() {
  LayerSet set;
  set.name = "test-pon";
  for (int k = 0; k < 14; ++k) {
    Layer layer{"layer" + std::to_string(k), {}};
    if (k < 4)
      layer.sources.map_polygons = {kSourceOf[k]};
    else
      layer.sources.boxes = {kSourceOf[k]};
    set.layers.push_back(layer);
  }
  return set;
}
const LayerSet kPaperLayers = PaperLayers();

// Argoverse's: the drivable raster then 7 box classes.
LayerSet ArgoverseLayers() {
  LayerSet set;
  set.layers.push_back({"drivable_area", {.rasters = {"drivable_area"}}});
  for (const char* name : {"VEHICLE", "PEDESTRIAN", "LARGE_VEHICLE", "BICYCLE", "BUS", "TRAILER", "MOTORCYCLE"})
    set.layers.push_back({name, {.boxes = {name}}});
  return set;
}
const LayerSet kArgoverseLayers = ArgoverseLayers();

// LabelContext with the grid and map of these tests, so each test states only
// what it changes.
struct TestContext : LabelContext {
  TestContext() { layers = &kPaperLayers; }
  GridSpec grid = kGrid;
  const MapIndex* map_index = nullptr;
  LabelContext Resolved() const {
    LabelContext c = *this;
    c.map = map_index;
    return c;
  }
};

LabelBits LabelCamera(const scene::Sample& sample, int camera, const TestContext& context,
                      LabelStats* stats = nullptr) {
  return labels::LabelCamera(sample, camera, context.grid, context.Resolved(), stats);
}
std::vector<LabelBits> LabelSample(const scene::Sample& sample, const TestContext& context) {
  return labels::LabelSample(sample, context.grid, context.Resolved());
}


// A level camera at world (0, 0, 1.5) looking along world +x: camera x
// (right) = world -y, y (down) = world -z, z (forward) = world +x. So BEV
// (x, z) is world (z, -x), exactly (the rotation is a permutation).
geom::Rigid3 LevelCamera() {
  geom::Rigid3 pose = geom::Rigid3::Identity();
  pose.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  pose.translation() = Eigen::Vector3d(0, 0, 1.5);
  return pose;
}

Point2 WorldOfBev(double x, double z) { return Point2(z, -x); }

scene::Camera MakeCamera(const geom::Rigid3& world_from_camera) {
  scene::Camera camera;
  camera.channel = "CAM_FRONT";
  camera.width_px = 800;
  camera.height_px = 600;
  // fu = 200, cu = 400: visible iff -2 <= x / z < 2.
  camera.intrinsics << 200, 0, 400, 0, 200, 300, 0, 0, 1;
  camera.world_from_camera = world_from_camera;
  return camera;
}

// Ground returns every 0.25 m over world x in [0, 14], y in [-9, 9]: every
// cell in the grid is crossed by some ray from the LiDAR at (0, 0, 1.8).
std::vector<Eigen::Vector3f> GroundLattice() {
  std::vector<Eigen::Vector3f> points;
  for (double x = 0.125; x < 14; x += 0.25)
    for (double y = -9; y <= 9; y += 0.25)
      points.emplace_back(static_cast<float>(x), static_cast<float>(y), 0.0f);
  return points;
}

scene::Sample MakeSample() {
  scene::Sample sample;
  sample.dataset = "nuscenes";
  sample.token = "t";
  sample.cameras.push_back(MakeCamera(LevelCamera()));
  sample.sweep.points = GroundLattice();
  sample.sweep.origin_in_points = Eigen::Vector3d(0, 0, 1.8);
  return sample;
}

scene::Box MakeBox(double x, double y, double yaw_rad, double length, double width,
                   int class_index) {
  scene::Box box;
  box.center_world = Eigen::Vector3d(x, y, 0.8);
  box.world_from_box_rotation =
      Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  box.length_m = length;
  box.width_m = width;
  box.height_m = 1.6;
  box.category = class_index >= 0 ? kSourceOf[class_index] : "animal";
  return box;
}

// The test's own point-in-polygon (crossing number towards +x).
bool InRing(const Ring& ring, const Point2& p) {
  bool inside = false;
  for (std::size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
    const Point2& a = ring[i];
    const Point2& b = ring[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
      inside = !inside;
  }
  return inside;
}

bool InPolygon(const Polygon2& polygon, const Point2& p) {
  if (!InRing(polygon.exterior, p)) return false;
  for (const Ring& h : polygon.holes)
    if (InRing(h, p)) return false;
  return true;
}

bool InBox(const scene::Box& box, const Point2& p) {
  const Eigen::Vector3d local = box.world_from_box_rotation.transpose() *
                                (Eigen::Vector3d(p.x(), p.y(), 0.8) - box.center_world);
  return std::abs(local.x()) < box.length_m / 2 && std::abs(local.y()) < box.width_m / 2;
}

struct MapFixture {
  std::vector<scene::MapPolygon> polygons;
  std::unique_ptr<MapIndex> index;
};

// World polygons with edges off the cell lattice (centres sit at world x =
// 1.25 + k/2, y = -4.75 + k/2).
const Polygon2 kLShape = {
    {{2.1, -4.3}, {9.6, -4.3}, {9.6, -2.1}, {4.4, -2.1}, {4.4, 3.3}, {2.1, 3.3}}, {}};
const Polygon2 kHoled = {{{6.3, -1.1}, {10.4, -0.4}, {10.2, 4.6}, {5.9, 4.1}},
                         {{{7.1, 0.4}, {9.3, 0.9}, {8.2, 3.2}}}};

MapFixture MakeMap(std::vector<scene::MapPolygon> polygons) {
  MapFixture f;
  f.polygons = std::move(polygons);
  f.index = std::make_unique<MapIndex>(f.polygons);
  return f;
}

TEST(LabelCameraTest, MapPolygonsFillExactCellSets) {
  const MapFixture map = MakeMap({{kSourceOf[kDrivable], kLShape, true}, {kSourceOf[kWalkway], kHoled, true}});
  scene::Sample sample = MakeSample();
  TestContext context;
  context.grid = kGrid;
  context.map_index = map.index.get();
  const LabelBits label = LabelCamera(sample, 0, context);
  int drivable = 0, walkway = 0;
  for (int r = 0; r < kGrid.rows; ++r)
    for (int c = 0; c < kGrid.cols; ++c) {
      const Point2 w = WorldOfBev(kGrid.CenterX(c), kGrid.CenterZ(r));
      std::uint16_t expected = 0;
      if (InPolygon(kLShape, w)) expected |= 1u << kDrivable;
      if (InPolygon(kHoled, w)) expected |= 1u << kWalkway;
      EXPECT_EQ(label.at(r, c) & kClassBits, expected) << r << "," << c;
      drivable += (expected >> kDrivable) & 1;
      walkway += (expected >> kWalkway) & 1;
    }
  // Cell centres sit at world x = 1.25 + r/2, y = 4.75 - c/2. The L's foot
  // holds x 2.25..9.25 (15) by y -4.25..-2.25 (5), its leg x 2.25..4.25 (5)
  // by y -1.75..3.25 (11).
  EXPECT_EQ(drivable, 15 * 5 + 5 * 11);
  EXPECT_GT(walkway, 50);
}

TEST(LabelCameraTest, RotatedBoxFillsCellsWhoseCentreIsInside) {
  scene::Sample sample = MakeSample();
  sample.boxes.push_back(MakeBox(6.1, 0.7, std::numbers::pi / 6, 4.2, 1.9, kCar));
  TestContext context;
  context.grid = kGrid;
  LabelStats stats;
  const LabelBits label = LabelCamera(sample, 0, context, &stats);
  EXPECT_EQ(stats.boxes_drawn, 1);
  int set = 0;
  for (int r = 0; r < kGrid.rows; ++r)
    for (int c = 0; c < kGrid.cols; ++c) {
      const bool inside = InBox(sample.boxes[0], WorldOfBev(kGrid.CenterX(c), kGrid.CenterZ(r)));
      EXPECT_EQ((label.at(r, c) >> kCar) & 1, inside ? 1 : 0) << r << "," << c;
      set += inside;
    }
  // 4.2 m x 1.9 m = 8 m^2, about 32 cells of 0.25 m^2.
  EXPECT_NEAR(set, 32, 6);
}

TEST(LabelCameraTest, FieldOfViewEdgesAreInvalid) {
  scene::Sample sample = MakeSample();
  TestContext context;
  context.grid = kGrid;
  // The lattice leaves azimuth gaps near the axis wider than the shadow
  // rule bridges; the ground trace's rays cross them.
  context.trace.rule = visibility::VisibilityRule::kGroundTrace;
  const LabelBits label = LabelCamera(sample, 0, context);
  // Visible iff -2 <= x / z < 2. Row 0 centre z = 1.25: |x| < 2.5, centres
  // x = -5 + (c + 0.5) / 2: c = 14 (x 2.25) in, 15 (2.75) out, 5 (-2.25) in,
  // 4 (-2.75) out. Every cell is reached by a ground ray.
  EXPECT_EQ((label.at(0, 14) >> kInvalidBit) & 1, 0);
  EXPECT_EQ((label.at(0, 15) >> kInvalidBit) & 1, 1);
  EXPECT_EQ((label.at(0, 5) >> kInvalidBit) & 1, 0);
  EXPECT_EQ((label.at(0, 4) >> kInvalidBit) & 1, 1);
  // From row 2 (z 2.25, |x| < 4.5) on, all but the outer columns are in view.
  for (int r = 4; r < kGrid.rows; ++r)
    for (int c = 0; c < kGrid.cols; ++c)
      EXPECT_EQ((label.at(r, c) >> kInvalidBit) & 1, 0) << r << "," << c;
}

TEST(LabelCameraTest, UnmappedObjectIsInvalidUnlessDropped) {
  scene::Sample sample = MakeSample();
  sample.boxes.push_back(MakeBox(7.3, -0.4, 0.2, 2.1, 1.3, -1));
  TestContext context;
  context.grid = kGrid;
  context.trace.rule = visibility::VisibilityRule::kGroundTrace;  // no box shadow
  LabelStats stats;
  const LabelBits as_invalid = LabelCamera(sample, 0, context, &stats);
  EXPECT_EQ(stats.boxes_unmapped, 1);
  context.unmapped = UnmappedPolicy::kDrop;
  const LabelBits dropped = LabelCamera(sample, 0, context);
  int footprint = 0;
  for (int r = 4; r < kGrid.rows; ++r)  // rows fully in view and observed
    for (int c = 0; c < kGrid.cols; ++c) {
      const bool inside = InBox(sample.boxes[0], WorldOfBev(kGrid.CenterX(c), kGrid.CenterZ(r)));
      EXPECT_EQ(as_invalid.at(r, c), inside ? 1u << kInvalidBit : 0u) << r << "," << c;
      EXPECT_EQ(dropped.at(r, c), 0u);
      footprint += inside;
    }
  EXPECT_GT(footprint, 5);
}

TEST(LabelCameraTest, MinLidarPointsDropsSparseBoxesAndKeepsUnknownCounts) {
  scene::Sample sample = MakeSample();
  sample.boxes.push_back(MakeBox(6, 0, 0, 2, 2, kCar));
  sample.boxes.back().num_lidar_points = 0;
  sample.boxes.push_back(MakeBox(9, 2, 0, 1, 1, kPedestrian));  // count unknown (-1)
  TestContext context;
  context.grid = kGrid;
  context.min_lidar_points = 1;
  LabelStats stats;
  const LabelBits label = LabelCamera(sample, 0, context, &stats);
  EXPECT_EQ(stats.boxes_dropped_few_points, 1);
  EXPECT_EQ(stats.boxes_drawn, 1);
  // World (6, 0) is BEV (0, 6): row 10, column 10 (centre (0.25, 6.25)).
  EXPECT_EQ((label.at(10, 10) >> kCar) & 1, 0);
  // World (9, 2) is BEV (-2, 9): centre (-1.75, 9.25) is row 16, column 6.
  EXPECT_EQ((label.at(16, 6) >> kPedestrian) & 1, 1);
}

TEST(LabelCameraTest, WallHidesTheGroundBehindIt) {
  scene::Sample sample = MakeSample();
  // Remove ground returns behind a wall at world x = 6 (|y| < 1.5) and put
  // the wall's returns there instead.
  std::vector<Eigen::Vector3f> points;
  for (const Eigen::Vector3f& p : sample.sweep.points) {
    // The ray from (0, 0) to p crosses x = 6 at y = 6 p.y / p.x.
    const bool behind = p.x() > 6 && std::abs(6 * p.y() / p.x()) < 1.5;
    if (!behind) points.push_back(p);
  }
  for (double y = -1.45; y < 1.5; y += 0.1)
    for (double h : {0.2, 0.5, 1.5, 2.5})
      points.emplace_back(6.0f, static_cast<float>(y), static_cast<float>(h));
  sample.sweep.points = points;
  TestContext context;
  context.grid = kGrid;
  const LabelBits label = LabelCamera(sample, 0, context);
  // BEV column 10 (x 0.25) is world y -0.25. Row r centre z = 1.25 + r / 2.
  EXPECT_EQ((label.at(8, 10) >> kInvalidBit) & 1, 0);  // world x 5.25, before the wall
  EXPECT_EQ((label.at(9, 10) >> kInvalidBit) & 1, 0);  // x 5.75
  for (int r = 11; r < kGrid.rows; ++r)                // x >= 6.75: hidden
    EXPECT_EQ((label.at(r, 10) >> kInvalidBit) & 1, 1) << r;
  EXPECT_EQ((label.at(16, 2) >> kInvalidBit) & 1, 0);  // x 9.25, y 3.75: beside it
}

TEST(LabelCameraTest, PreviousSweepsFillWhatTheCurrentOneMissed) {
  scene::Sample sample = MakeSample();
  // The current sweep only sees world x < 6; an older one, taken 2 m behind
  // (world x = -2, same world frame), sees everything.
  scene::Sweep older = sample.sweep;
  older.world_from_points.translation() = Eigen::Vector3d(-2, 0, 0);
  for (Eigen::Vector3f& p : older.points) p.x() += 2;  // same world points
  std::erase_if(sample.sweep.points, [](const Eigen::Vector3f& p) { return p.x() >= 6; });
  sample.previous_sweeps.push_back(older);
  TestContext context;
  context.grid = kGrid;
  // The ground trace stops at the last ground return (the shadow rule would
  // see beyond it; ShadowRuleTest covers its accumulation).
  context.trace.rule = visibility::VisibilityRule::kGroundTrace;
  const LabelBits current_only = LabelCamera(sample, 0, context);
  context.num_previous_sweeps = 1;
  const LabelBits accumulated = LabelCamera(sample, 0, context);
  // Column 10, row 16: world (9.25, -0.25), beyond the current sweep's reach.
  EXPECT_EQ((current_only.at(16, 10) >> kInvalidBit) & 1, 1);
  EXPECT_EQ((accumulated.at(16, 10) >> kInvalidBit) & 1, 0);
  EXPECT_EQ((current_only.at(6, 10) >> kInvalidBit) & 1, 0);  // world x 4.25: seen by both
  EXPECT_EQ((accumulated.at(6, 10) >> kInvalidBit) & 1, 0);
}

TEST(LabelCameraTest, AnnotatedBoxShadowsTheGroundBehindIt) {
  // A 1.6 m car at world x 6..8, y -3.25..-1.25 that no return hit; the
  // LiDAR 1.8 m up sees over it only from 8 * 1.8 / 0.2 = 72 m on.
  scene::Sample sample = MakeSample();
  sample.boxes.push_back(MakeBox(7, -2.25, 0, 2, 2, kCar));
  TestContext context;
  const LabelBits shadow = LabelCamera(sample, 0, context);
  context.trace.rule = visibility::VisibilityRule::kGroundTrace;
  const LabelBits ground_trace = LabelCamera(sample, 0, context);
  // Column 14 (x 2.25) is world y -2.25; row r centre z = 1.25 + r / 2.
  EXPECT_EQ((shadow.at(8, 14) >> kInvalidBit) & 1, 0);   // world x 5.25, before it
  EXPECT_EQ((shadow.at(16, 14) >> kInvalidBit) & 1, 1);  // x 9.25, behind it
  EXPECT_EQ((shadow.at(19, 14) >> kInvalidBit) & 1, 1);  // x 10.75
  EXPECT_EQ((shadow.at(16, 4) >> kInvalidBit) & 1, 0);   // x 9.25, y 2.75: beside it
  // The ground trace ignores the annotations: its rays reach the lattice there.
  EXPECT_EQ((ground_trace.at(16, 14) >> kInvalidBit) & 1, 0);
}

TEST(LabelCameraTest, ObjectsTheLidarHitAreObservedTheGroundBehindThemIsNot) {
  // The car of AnnotatedBoxShadowsTheGroundBehindIt (world x 6..8, y
  // -3.25..-1.25). Its footprint rows 10..13 (x 6.25..7.75) in column 14
  // (y -2.25) hold the car; row 16 (x 9.25) is the ground behind it.
  const auto label_with = [](int num_lidar_points, bool return_on_box) {
    scene::Sample sample = MakeSample();
    sample.boxes.push_back(MakeBox(7, -2.25, 0, 2, 2, kCar));
    sample.boxes.back().num_lidar_points = num_lidar_points;
    // No ground return under the car: the LiDAR cannot see through it.
    std::erase_if(sample.sweep.points, [](const Eigen::Vector3f& p) {
      return p.x() > 6 && p.x() < 8 && p.y() > -3.25 && p.y() < -1.25;
    });
    if (return_on_box) sample.sweep.points.emplace_back(6.05f, -2.25f, 1.0f);  // its near face
    TestContext context;
    return LabelCamera(sample, 0, context);
  };
  const int car = kCar;  // the class is its bit
  // Hit (the annotation's count, or, where the dataset has none, a return
  // inside the box): the car's cells are valid and hold the car.
  for (const LabelBits& label : {label_with(25, true), label_with(-1, true)})
    for (int r = 10; r <= 13; ++r) {
      EXPECT_EQ((label.at(r, 14) >> kInvalidBit) & 1, 0) << r;
      EXPECT_EQ((label.at(r, 14) >> car) & 1, 1) << r;
      EXPECT_EQ((label.at(16, 14) >> kInvalidBit) & 1, 1);  // still hidden behind it
    }
  // Not hit by the annotation's own count: the return on its near face
  // shadows the cells behind it, the car's far cells among them.
  const LabelBits not_hit = label_with(0, true);
  EXPECT_EQ((not_hit.at(13, 14) >> kInvalidBit) & 1, 1);
  EXPECT_EQ((not_hit.at(16, 14) >> kInvalidBit) & 1, 1);
}

TEST(LabelCameraTest, AReturnInsideTheBoxIsFoundInTheSweepsOwnFrame) {
  // The car of the test above without a point count (-1, as on Argoverse):
  // a return 5 cm inside its near face (world x 6.05) hits it, one 5 cm
  // outside (x 5.95) does not. The sweep is stored in a LiDAR frame yawed by
  // 40 degrees and 3 m off the world origin (the boxes stay in the world):
  // the test of the return against the box must go through the pose.
  const auto label_with = [](float return_x, bool yawed) {
    scene::Sample sample = MakeSample();
    sample.boxes.push_back(MakeBox(7, -2.25, 0, 2, 2, kCar));
    sample.boxes.back().num_lidar_points = -1;
    // The ground under the car and on its edges (a lattice return on its
    // boundary is inside it) goes.
    std::erase_if(sample.sweep.points, [](const Eigen::Vector3f& p) {
      return p.x() > 5.9 && p.x() < 8.1 && p.y() > -3.35 && p.y() < -1.15;
    });
    sample.sweep.points.emplace_back(return_x, -2.25f, 1.0f);
    if (yawed) {
      geom::Rigid3 world_from_lidar = geom::Rigid3::Identity();
      world_from_lidar.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      world_from_lidar.translation() = Eigen::Vector3d(-2, 1.5, 0.3);
      const geom::Rigid3 lidar_from_world = world_from_lidar.inverse();
      for (Eigen::Vector3f& p : sample.sweep.points) p = (lidar_from_world * p.cast<double>()).cast<float>();
      sample.sweep.origin_in_points = lidar_from_world * sample.sweep.origin_in_points;
      sample.sweep.world_from_points = world_from_lidar;
    }
    TestContext context;
    return LabelCamera(sample, 0, context);
  };
  for (const bool yawed : {false, true}) {
    const LabelBits hit = label_with(6.05f, yawed);
    const LabelBits missed = label_with(5.95f, yawed);
    // Row 13 (x 7.75) is the car's far end: observed only when the car was hit.
    EXPECT_EQ((hit.at(13, 14) >> kInvalidBit) & 1, 0) << yawed;
    EXPECT_EQ((missed.at(13, 14) >> kInvalidBit) & 1, 1) << yawed;
    // Row 8 (x 5.25), before the car, is seen either way.
    EXPECT_EQ((hit.at(8, 14) >> kInvalidBit) & 1, 0) << yawed;
    EXPECT_EQ((missed.at(8, 14) >> kInvalidBit) & 1, 0) << yawed;
  }
}

// The bucketed search against every return tested against every box, on a
// busy street: 300 boxes turned every way (cars to 16 m buses, flat and
// tall), 80 000 returns, a third of them within 15 cm of the faces of the
// even-numbered boxes (odd ones get only the scattered returns), non-finite
// ones among them, the sweep in a yawed, shifted, tilted frame; boxes with a
// point count keep it.
TEST(BoxesHitByKeyframeTest, EqualsTestingEveryReturnAgainstEveryBox) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(0, 1);
  scene::Sample sample;
  geom::Rigid3 world_from_lidar = geom::Rigid3::Identity();
  world_from_lidar.linear() = (Eigen::AngleAxisd(2.1, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
  world_from_lidar.translation() = Eigen::Vector3d(1234.5, -876.25, 12.0);
  sample.sweep.world_from_points = world_from_lidar;
  for (int b = 0; b < 300; ++b) {
    scene::Box box;
    box.center_world = world_from_lidar * Eigen::Vector3d(300 * unit(rng) - 150, 300 * unit(rng) - 150,
                                                          2 * unit(rng) - 1);
    box.world_from_box_rotation = (Eigen::AngleAxisd(7 * unit(rng), Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(0.2 * unit(rng), Eigen::Vector3d::UnitY()))
                                      .toRotationMatrix();
    box.length_m = 0.3 + 15.7 * unit(rng) * unit(rng);
    box.width_m = 0.3 + 3 * unit(rng);
    box.height_m = 0.2 + 4 * unit(rng);
    box.num_lidar_points = b % 10 == 0 ? 3 : b % 10 == 1 ? 0 : -1;
    sample.boxes.push_back(box);
  }
  const geom::Rigid3 lidar_from_world = world_from_lidar.inverse();
  for (int i = 0; i < 80000; ++i) {
    Eigen::Vector3d p(320 * unit(rng) - 160, 320 * unit(rng) - 160, 6 * unit(rng) - 3);
    if (i % 3 == 0) {  // near a box face: inside or just outside
      const scene::Box& box = sample.boxes[2 * (rng() % (sample.boxes.size() / 2))];
      const Eigen::Vector3d half(0.5 * box.length_m, 0.5 * box.width_m, 0.5 * box.height_m);
      Eigen::Vector3d local(half.x() * (2 * unit(rng) - 1), half.y() * (2 * unit(rng) - 1),
                            half.z() * (2 * unit(rng) - 1));
      const int axis = static_cast<int>(rng() % 3);
      local[axis] = (unit(rng) < 0.5 ? -1 : 1) * (half[axis] + 0.3 * unit(rng) - 0.15);
      p = lidar_from_world * (box.center_world + box.world_from_box_rotation * local);
    }
    sample.sweep.points.push_back(p.cast<float>());
  }
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  sample.sweep.points.insert(sample.sweep.points.begin() + 100,
                             {{nan, 0, 0}, {0, nan, 0}, {0, 0, nan}, {inf, 0, 0}, {0, -inf, 0}, {0, 0, inf}});

  std::vector<bool> expected(sample.boxes.size());
  int found = 0, missed = 0;
  for (std::size_t b = 0; b < sample.boxes.size(); ++b) {
    const scene::Box& box = sample.boxes[b];
    if (box.num_lidar_points >= 0) {
      expected[b] = box.num_lidar_points > 0;
      continue;
    }
    for (const Eigen::Vector3f& p : sample.sweep.points) {
      const Eigen::Vector3d local = box.world_from_box_rotation.transpose() *
                                    (world_from_lidar * p.cast<double>() - box.center_world);
      if (std::abs(local.x()) <= 0.5 * box.length_m && std::abs(local.y()) <= 0.5 * box.width_m &&
          std::abs(local.z()) <= 0.5 * box.height_m) {
        expected[b] = true;
        break;
      }
    }
    (expected[b] ? found : missed)++;
  }
  EXPECT_EQ(BoxesHitByKeyframe(sample), expected);
  EXPECT_GT(found, 100);  // both answers are common
  EXPECT_GT(missed, 10);
}

TEST(LabelSampleTest, SharedWorkGivesTheSameLabelsAsPerCamera) {
  const MapFixture map = MakeMap({{kSourceOf[kDrivable], kLShape, true}, {kSourceOf[kWalkway], kHoled, true}});
  scene::Sample sample = MakeSample();
  geom::Rigid3 yawed = geom::Rigid3::Identity();
  yawed.linear() =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix() * LevelCamera().linear();
  yawed.translation() = Eigen::Vector3d(0.3, 0.1, 1.5);
  sample.cameras.push_back(MakeCamera(yawed));
  sample.boxes.push_back(MakeBox(6.1, 0.7, 0.5, 4.2, 1.9, kCar));
  for (Semantics semantics : {Semantics::kDefault, Semantics::kRoddick}) {
    TestContext context;
    context.grid = kGrid;
    context.semantics = semantics;
    context.map_index = map.index.get();
    const std::vector<LabelBits> labels = LabelSample(sample, context);
    ASSERT_EQ(labels.size(), 2u);
    EXPECT_TRUE(labels[0] == LabelCamera(sample, 0, context));
    EXPECT_TRUE(labels[1] == LabelCamera(sample, 1, context));
    EXPECT_FALSE(labels[0] == labels[1]);
  }
}

TEST(LabelCameraTest, InvalidMapPolygonsAreSkippedAndCounted) {
  const Polygon2 bowtie = {{{3, -2}, {8, 2}, {8, -2}, {3, 2}}, {}};
  const MapFixture map = MakeMap({{kSourceOf[kDrivable], bowtie, true}, {kSourceOf[kDrivable], kLShape, false}});
  EXPECT_EQ(map.index->num_invalid(), 2);
  scene::Sample sample = MakeSample();
  TestContext context;
  context.grid = kGrid;
  context.map_index = map.index.get();
  LabelStats stats;
  const LabelBits label = LabelCamera(sample, 0, context, &stats);
  EXPECT_EQ(stats.polygons_skipped_invalid, 2);
  for (std::size_t i = 0; i < label.size(); ++i) EXPECT_EQ(label.data()[i] & kClassBits, 0);
}

// ---- Reference ("roddick") semantics against the test's own implementation
// of the documented rules. Shapes are axis-aligned in grid units, where every
// convex scan conversion fills the lattice points of the closed polygon.

double BankersRound(double v) {
  const double f = std::floor(v);
  const double d = v - f;
  if (d < 0.5) return f;
  if (d > 0.5) return f + 1;
  return std::fmod(f, 2.0) == 0 ? f : f + 1;
}

struct GridRect {
  int c0, r0, c1, r1;
};  // closed, in grid units

// A world rectangle [x0, x1] x [y0, y1] in the level camera's BEV, clipped to
// the window, vertices rounded half to even.
GridRect ToGrid(double wx0, double wy0, double wx1, double wy1) {
  const double bx0 = std::max(-wy1, kGrid.x_min_m), bx1 = std::min(-wy0, kGrid.x_max_m());
  const double bz0 = std::max(wx0, kGrid.z_min_m), bz1 = std::min(wx1, kGrid.z_max_m());
  const double res = kGrid.resolution_m;
  return {static_cast<int>(BankersRound((bx0 - kGrid.x_min_m) / res)),
          static_cast<int>(BankersRound((bz0 - kGrid.z_min_m) / res)),
          static_cast<int>(BankersRound((bx1 - kGrid.x_min_m) / res)),
          static_cast<int>(BankersRound((bz1 - kGrid.z_min_m) / res))};
}

bool InRect(const GridRect& g, int r, int c) {
  return c >= g.c0 && c <= g.c1 && r >= g.r0 && r <= g.r1;
}

Polygon2 WorldRect(double x0, double y0, double x1, double y1) {
  return {{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, {}};
}

TEST(RoddickSemanticsTest, MatchesIndependentReferenceImplementation) {
  // Drivable: a rectangle reaching past the window's far and right edges
  // (clipped), whose bottom edge world x = 2.25 is grid z 2.5 -> 2 (even) and
  // left edge y = 3.25 -> BEV x -3.25 -> grid 3.5 -> 4. Walkway: a rectangle
  // with a hole, whose (closed) convex fill is cleared with 0.
  Polygon2 walk = WorldRect(3.0, -2.0, 8.0, 2.0);
  walk.holes.push_back({{4.75, -1.25}, {6.25, -1.25}, {6.25, 0.75}, {4.75, 0.75}});
  const MapFixture map =
      MakeMap({{kSourceOf[kDrivable], WorldRect(2.25, -9.0, 14.0, 3.25), true}, {kSourceOf[kWalkway], walk, true}});
  scene::Sample sample = MakeSample();
  sample.boxes.push_back(MakeBox(9.0, 1.0, 0, 2.0, 1.0, kCar));  // x 8..10, y 0.5..1.5
  sample.boxes.push_back(
      MakeBox(4.0, 3.0, std::numbers::pi / 2, 1.0, 2.0, -1));  // unmapped, rotated 90
  // A few returns, in the world = LiDAR frame.
  sample.sweep.points = {{5.0f, 0.0f, 0.0f},
                         {9.5f, -2.0f, 0.3f},
                         {3.0f, 1.0f, -1.0f},
                         {9.0f, -0.2f, 0.0f},
                         {-4.0f, 0.0f, 0.0f}};
  TestContext context;
  context.grid = kGrid;
  context.semantics = Semantics::kRoddick;
  context.map_index = map.index.get();
  const LabelBits label = LabelCamera(sample, 0, context);

  const GridRect drivable = ToGrid(2.25, -9.0, 14.0, 3.25);
  EXPECT_EQ(drivable.r0, 2);
  EXPECT_EQ(drivable.c0, 4);
  const GridRect walk_outer = ToGrid(3.0, -2.0, 8.0, 2.0);
  const GridRect walk_hole = ToGrid(4.75, -1.25, 6.25, 0.75);
  const GridRect car = ToGrid(8.0, 0.5, 10.0, 1.5);
  const GridRect unmapped = ToGrid(3.0, 2.5, 5.0, 3.5);  // yaw 90: length along y
  // Bins: camera (x, z) = (-y, x) for the level camera at the origin.
  const double w = kGrid.resolution_m / kGrid.z_max_m();
  const int num_rays = static_cast<int>(std::lround((kGrid.x_max_m() - kGrid.x_min_m) / w));
  std::vector<double> depth(num_rays, 0.0);
  for (const Eigen::Vector3f& p : sample.sweep.points) {
    const double x = -p.y(), z = p.x();
    if (z <= 0) continue;
    const double ray = BankersRound(x / z / w - kGrid.x_min_m / w);
    if (ray > 0 && ray < num_rays)
      depth[static_cast<int>(ray)] = std::max(depth[static_cast<int>(ray)], z);
  }
  int visible = 0;
  for (int r = 0; r < kGrid.rows; ++r)
    for (int c = 0; c < kGrid.cols; ++c) {
      const double x = kGrid.x_min_m + c * kGrid.resolution_m,
                   z = kGrid.z_min_m + r * kGrid.resolution_m;
      std::uint16_t expected = 0;
      if (InRect(drivable, r, c)) expected |= 1u << kDrivable;
      if (InRect(walk_outer, r, c) && !InRect(walk_hole, r, c)) expected |= 1u << kWalkway;
      if (InRect(car, r, c)) expected |= 1u << kCar;
      const double u = x / z * 200 + 400;
      const bool in_fov = u >= 0 && u < 800;
      const int ray = static_cast<int>(BankersRound(x / z / w - kGrid.x_min_m / w));
      const bool occluded = depth[ray] < z;
      if (InRect(unmapped, r, c) || !in_fov || occluded) expected |= 1u << kInvalidBit;
      visible += in_fov && !occluded;
      EXPECT_EQ(label.at(r, c), expected) << r << "," << c;
    }
  EXPECT_GT(visible, 3);  // some cells are visible, so the bins are exercised
}

TEST(RoddickSemanticsTest, ConcaveMapPolygonDiffersFromDefault) {
  // A U opening away from the camera: the reference's fillConvexPoly fills
  // the bay between the arms; the exact fill does not.
  const Polygon2 bay_u = {{{2.1, -4.1},
                           {9.9, -4.1},
                           {9.9, -1.9},
                           {4.1, -1.9},
                           {4.1, 1.9},
                           {9.9, 1.9},
                           {9.9, 4.1},
                           {2.1, 4.1}},
                          {}};
  const MapFixture map = MakeMap({{kSourceOf[kDrivable], bay_u, true}});
  scene::Sample sample = MakeSample();
  TestContext context;
  context.grid = kGrid;
  context.map_index = map.index.get();
  const LabelBits exact = LabelCamera(sample, 0, context);
  context.semantics = Semantics::kRoddick;
  const LabelBits compat = LabelCamera(sample, 0, context);
  // The bay is world x in (4.1, 9.9), |y| < 1.9: BEV |x| < 1.9, z in (4.1, 9.9).
  int differ = 0;
  for (int r = 8; r <= 16; ++r)      // centre z 5.25 .. 9.25, corner z 5 .. 9
    for (int c = 7; c <= 12; ++c) {  // centre x -1.25 .. 1.25, corner x -1.5 .. 1
      EXPECT_EQ((exact.at(r, c) >> kDrivable) & 1, 0) << r << "," << c;
      EXPECT_EQ((compat.at(r, c) >> kDrivable) & 1, 1) << r << "," << c;
      ++differ;
    }
  EXPECT_EQ(differ, 9 * 6);
}

TEST(RoddickSemanticsTest, TopCornersThroughExtrinsicSeeCameraPitch) {
  // Pitched down by 0.35 rad: the affine ignores height, the extrinsic rule
  // moves the 3-D top corners into the camera frame.
  const double theta = 0.35;
  geom::Rigid3 pitched = LevelCamera();
  pitched.linear() =
      pitched.linear() * Eigen::AngleAxisd(-theta, Eigen::Vector3d::UnitX()).toRotationMatrix();
  scene::Sample sample = MakeSample();
  sample.cameras[0] = MakeCamera(pitched);
  const scene::Box box = MakeBox(8.0, 0.0, 0, 2.0, 2.0, kCar);  // x 7..9, |y| < 1, top z 1.6
  sample.boxes.push_back(box);
  TestContext context;
  context.grid = kGrid;
  context.semantics = Semantics::kRoddick;
  context.box_corners = BoxCornerRule::kTopThroughExtrinsic;
  const LabelBits top = LabelCamera(sample, 0, context);
  context.box_corners = BoxCornerRule::kBottomThroughBevAffine;
  const LabelBits bottom = LabelCamera(sample, 0, context);
  // The camera's forward axis in the world is f = (cos t, 0, -sin t), its x
  // axis stays world -y. Top corners (world x 7 | 9, y +-1, z 1.6):
  // z_cam = f . (p - (0, 0, 1.5)) = x cos t - 0.1 sin t. The affine keeps rows
  // x, y of f, so bottom corners map to z = x / cos t. Both give x = -y.
  const double c = std::cos(theta), s = std::sin(theta);
  const auto grid_row = [](double z) { return static_cast<int>(BankersRound((z - 1.0) / 0.5)); };
  const int top_r0 = grid_row(7 * c - 0.1 * s), top_r1 = grid_row(9 * c - 0.1 * s);
  const int bot_r0 = grid_row(7 / c), bot_r1 = grid_row(9 / c);
  ASSERT_NE(top_r0, bot_r0);
  for (int r = 0; r < kGrid.rows; ++r) {
    // Column 10 is BEV x = 0 at its corner, inside |x| < 1 for both rules.
    EXPECT_EQ((top.at(r, 10) >> kCar) & 1, (r >= top_r0 && r <= top_r1) ? 1 : 0) << r;
    EXPECT_EQ((bottom.at(r, 10) >> kCar) & 1, (r >= bot_r0 && r <= bot_r1) ? 1 : 0) << r;
  }
}

}  // namespace
}  // namespace bev::labels

namespace bev::labels {
namespace {

// A 1 m/px drivable raster over world x in [0, 20), y in [-10, 10): pixel
// (col, row) = (x, y + 10); columns 4..7 drivable. Bilinear between pixel
// centres crosses 0.5 at x = 3.5 and x = 7.5 exactly.
std::shared_ptr<const scene::RasterMap> StripeRaster() {
  auto map = std::make_shared<scene::RasterMap>();
  map->layer = "drivable_area";
  map->rows = 20;
  map->cols = 20;
  map->values.assign(400, 0);
  for (int row = 0; row < 20; ++row)
    for (int col = 4; col <= 7; ++col) map->values[row * 20 + col] = 1;
  map->pixel_from_world << 1, 0, 0, 0, 1, 10, 0, 0, 1;
  return map;
}

TEST(LabelRasterMapTest, DefaultSamplesBilinearAtCellCentres) {
  scene::Sample sample = MakeSample();
  sample.raster_map = StripeRaster();
  TestContext context;
  context.grid = kGrid;
  context.layers = &kArgoverseLayers;
  const LabelBits label = LabelCamera(sample, 0, context);
  // BEV z = world x; cell centres z = 1.25 + 0.5 r lie in [3.5, 7.5] for r = 5..12.
  for (int row = 0; row < kGrid.rows; ++row)
    for (int col = 0; col < kGrid.cols; ++col)
      EXPECT_EQ(label.at(row, col) & 1, (row >= 5 && row <= 12) ? 1 : 0) << row << "," << col;
}

TEST(LabelRasterMapTest, CompatSplineMatchesWithOrWithoutPreparedRasters) {
  scene::Sample sample = MakeSample();
  sample.raster_map = StripeRaster();
  TestContext context;
  context.grid = kGrid;
  context.layers = &kArgoverseLayers;
  context.semantics = Semantics::kRoddick;
  const LabelBits unprepared = LabelCamera(sample, 0, context);
  PreparedRasters prepared;
  context.prepared_rasters = &prepared;
  EXPECT_EQ(LabelCamera(sample, 0, context), unprepared);
  // Corners z = 1 + 0.5 r: the spline interpolates the samples, so z in [4, 7]
  // (r = 6..12) is drivable and z <= 3 or z >= 8 (r <= 4, r >= 14) is not.
  for (int col = 0; col < kGrid.cols; ++col) {
    for (int row = 6; row <= 12; ++row) EXPECT_EQ(unprepared.at(row, col) & 1, 1) << row;
    for (int row : {0, 2, 4, 14, 16, 19}) EXPECT_EQ(unprepared.at(row, col) & 1, 0) << row;
  }
}

}  // namespace
}  // namespace bev::labels

namespace bev::labels {
namespace {

// An ego pose at world (100, 50) with yaw 30 degrees and a roll and pitch the
// ground views must ignore.
geom::Rigid3 TiltedEgo(double yaw_deg) {
  const double d = std::numbers::pi / 180;
  geom::Rigid3 pose = geom::Rigid3::Identity();
  pose.linear() = (Eigen::AngleAxisd(yaw_deg * d, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(-3 * d, Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(5 * d, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  pose.translation() = Eigen::Vector3d(100, 50, 0.4);
  return pose;
}

// World (x, y) of ego-frame (x, y) under a yaw-only pose, written out by hand.
Point2 WorldOfEgo(double x, double y, double yaw_deg) {
  const double a = yaw_deg * std::numbers::pi / 180;
  return Point2(100 + std::cos(a) * x - std::sin(a) * y, 50 + std::sin(a) * x + std::cos(a) * y);
}

// Cell centres of a [-10, 10)^2 ego grid at 0.5 m, index [i, j].
constexpr double kEgoRes = 0.5;
double EgoCentre(int index) { return -10 + (index + 0.5) * kEgoRes; }

TEST(LabelGroundViewTest, PolygonAndBoxAtAYawedTiltedPoseGiveExactCells) {
  const double yaw = 30;
  // A rectangle x in [2.1, 6.3], y in [-1.4, 3.2] of the ego frame, in world.
  Polygon2 square;
  for (const auto& [x, y] : {std::pair{2.1, -1.4}, {6.3, -1.4}, {6.3, 3.2}, {2.1, 3.2}})
    square.exterior.push_back(WorldOfEgo(x, y, yaw));
  const MapFixture map = MakeMap({{kSourceOf[kDrivable], square, true}});
  scene::Sample sample = MakeSample();
  sample.world_from_ego = TiltedEgo(yaw);
  // A car at ego (-4, -5), 10 degrees off the ego's heading, 4 m x 2 m.
  scene::Box box = MakeBox(0, 0, (yaw + 10) * std::numbers::pi / 180, 4.0, 2.0, kCar);
  const Point2 centre = WorldOfEgo(-4, -5, yaw);
  box.center_world = Eigen::Vector3d(centre.x(), centre.y(), 0.8);
  sample.boxes.push_back(box);

  TestContext context;
  context.map_index = map.index.get();
  const geom::GroundGrid grid{-10, 10, -10, 10, kEgoRes};
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, grid)};
  LabelStats stats;
  const SampleLabeler labeler(sample, context.Resolved(), views, &stats);
  const LabelBits label = labeler.Label<std::uint16_t>(0, -1);
  ASSERT_EQ(label.spec().rows, 40);
  ASSERT_EQ(label.spec().cols, 40);
  const double b = 10 * std::numbers::pi / 180;
  int drivable = 0, cars = 0;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) {
      const double x = EgoCentre(i), y = EgoCentre(j);
      const bool in_square = x > 2.1 && x < 6.3 && y > -1.4 && y < 3.2;
      // The car's own frame: rotate (x, y) - (-4, -5) by -10 degrees.
      const double u = std::cos(b) * (x + 4) + std::sin(b) * (y + 5);
      const double v = -std::sin(b) * (x + 4) + std::cos(b) * (y + 5);
      const bool in_car = std::abs(u) < 2 && std::abs(v) < 1;
      EXPECT_EQ((label.at(i, j) >> kDrivable) & 1, in_square) << i << "," << j;
      EXPECT_EQ((label.at(i, j) >> kCar) & 1, in_car) << i << "," << j;
      drivable += in_square;
      cars += in_car;
    }
  // 9 x 9 centres of 0.5 m inside 4.2 m x 4.6 m; the car: ~8 m^2 of 0.25 m^2 cells.
  EXPECT_EQ(drivable, 81);
  EXPECT_NEAR(cars, 32, 4);
  EXPECT_EQ(stats.boxes_drawn, 1);
}

TEST(LabelGroundViewTest, TheTraceReachesCornersSeventyMetresAway) {
  scene::Sample sample;
  sample.world_from_ego = geom::Rigid3::Identity();
  sample.world_from_ego.linear() =
      Eigen::AngleAxisd(std::numbers::pi / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  sample.sweep.world_from_points = sample.world_from_ego;
  sample.sweep.origin_in_points = Eigen::Vector3d(0, 0, 1.8);
  // Ground returns along the ray to the centre of cell [199, 198], ego
  // (49.75, 49.25): world (0.35, 70.0), 70 m away. (Not the exact corner
  // diagonal: that ray runs along a trace-cell border, where a view cell's
  // world x of ~1e-15 would pick a side by rounding.)
  for (int k = 8; k <= 200; ++k)
    sample.sweep.points.emplace_back(static_cast<float>(49.75 * k / 200),
                                     static_cast<float>(49.25 * k / 200), 0.0f);
  const LayerSet no_layers;
  LabelContext context;
  context.layers = &no_layers;
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, geom::GroundGrid{})};
  LabelStats stats;
  const LabelBits label = SampleLabeler(sample, context, views, &stats).Label<std::uint16_t>(0, -1);
  EXPECT_EQ(label.at(199, 198), 0) << "the far corner's cell holds a return: observed";
  EXPECT_EQ(label.at(199, 0), 1) << "no ray went there: INVALID";
  // The paper's 60 m trace would not reach it: the extent must follow the view.
  EXPECT_GT(std::hypot(49.75, 49.25), 60.0);
  // The ray's cells beyond the old 60 m (a ray marks 0.25 m trace cells, so
  // the 0.5 m view cells whose centres it passes: a few per metre).
  int observed_far = 0;
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 200; ++j) {
      const double x = -50 + (i + 0.5) * 0.5, y = -50 + (j + 0.5) * 0.5;
      observed_far += label.at(i, j) == 0 && std::hypot(x, y) > 60;
    }
  EXPECT_GE(observed_far, 5);
}

TEST(LabelGroundViewTest, FovOfCamerasInvalidatesWhatNoCameraSees) {
  scene::Sample sample = MakeSample();  // one camera looking along world +x
  sample.world_from_ego = geom::Rigid3::Identity();
  TestContext context;
  context.fov_of_cameras = true;
  const geom::GroundGrid grid{-10, 10, -10, 10, kEgoRes};
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, grid)};
  LabelStats stats;
  const LabelBits label =
      SampleLabeler(sample, context.Resolved(), views, &stats).Label<std::uint16_t>(0, -1);
  // fu 200, cu 400, width 800: visible iff |camera x / z| < 2, z > 0, i.e.
  // ego x > 0 and |y| < 2 x (the camera sits at the ego origin).
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) {
      const double x = EgoCentre(i), y = EgoCentre(j);
      const bool seen = x > 0 && -y / x >= -2 && -y / x < 2;
      if (!seen) EXPECT_EQ(label.at(i, j) >> kInvalidBit, 1) << i << "," << j;
    }
  EXPECT_EQ(label.at(30, 20) >> kInvalidBit, 0) << "ahead, on the ground lattice";
}

TEST(LabelGroundViewTest, MapLinesSetCellsWithinHalfTheirWidth) {
  // A divider along ego y at x = 3.1 from y = -4 to 6, then to (8, 6); 1.2 m wide.
  std::vector<scene::MapLine> lines = {{"lane_divider", {{3.1, -4.0}, {3.1, 6.0}, {8.0, 6.0}}},
                                       {"road_divider", {{-9.0, -9.0}, {-9.0, -9.0}}}};
  const MapIndex map({}, lines);
  LayerSet set;
  set.layers.push_back({"divider", {.map_lines = {"lane_divider", "road_divider"}, .line_width_m = 1.2}});
  scene::Sample sample = MakeSample();
  sample.world_from_ego = geom::Rigid3::Identity();
  LabelContext context;
  context.layers = &set;
  context.map = &map;
  const geom::GroundGrid grid{-10, 10, -10, 10, kEgoRes};
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, grid)};
  LabelStats stats;
  const LabelBits label = SampleLabeler(sample, context, views, &stats).Label<std::uint16_t>(0, -1);
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) {
      const double x = EgoCentre(i), y = EgoCentre(j);
      // Distance to the two legs and to the one-point line (a disc), by hand.
      const double leg1 = std::hypot(x - 3.1, y < -4 ? y + 4 : (y > 6 ? y - 6 : 0.0));
      const double leg2 = std::hypot(x < 3.1 ? x - 3.1 : (x > 8 ? x - 8 : 0.0), y - 6);
      const double dot = std::hypot(x + 9, y + 9);
      const bool in = std::min({leg1, leg2, dot}) <= 0.6;
      EXPECT_EQ(label.at(i, j) & 1, in) << i << "," << j;
    }
  // x = 3.1 +- 0.6: the centres 2.75 and 3.25 (x = 2.25 is 0.85 away).
  EXPECT_EQ(label.at(25, 20) & 1, 1);  // (2.75, 0.25)
  EXPECT_EQ(label.at(24, 20) & 1, 0);  // (2.25, 0.25)
}

TEST(LabelGroundViewTest, WideLayerSetsSetBitsAboveFifteen) {
  LayerSet wide;
  for (int k = 0; k < 19; ++k) wide.layers.push_back({"filler" + std::to_string(k), {.boxes = {"none"}}});
  wide.layers.push_back({"car", {.boxes = {"vehicle.*"}}});  // bit 19, INVALID = bit 20
  scene::Sample sample = MakeSample();
  sample.world_from_ego = geom::Rigid3::Identity();
  sample.boxes.push_back(MakeBox(5, 0, 0, 2, 2, kCar));  // vehicle.car, x 4..6, y -1..1
  LabelContext context;
  context.layers = &wide;
  const geom::GroundGrid grid{-10, 10, -10, 10, kEgoRes};
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, grid)};
  LabelStats stats;
  const WideLabelBits label = SampleLabeler(sample, context, views, &stats).Label<std::uint64_t>(0, -1);
  int cars = 0;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) {
      const std::uint64_t v = label.at(i, j);
      EXPECT_EQ(v & ~((std::uint64_t{1} << 19) | (std::uint64_t{1} << 20)), 0u);
      cars += (v >> 19) & 1;
    }
  EXPECT_EQ(cars, 16);  // 4 x 4 centres of 0.5 m inside 2 m x 2 m
  EXPECT_EQ((label.at(29, 20) >> 19) & 1, 1u);  // ego (4.75, 0.25)
}

// MapIndex::LinesNear through its tree equals the plain scan it replaced:
// the lines of the layer, in map order, whose bounding box meets the window's.
TEST(MapIndexTest, LinesNearEqualsABoundingBoxScanOfRandomLines) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coord(-400, 400), step(-25, 25),
      angle(0, 2 * std::numbers::pi);
  std::uniform_int_distribution<int> num_points(1, 6);
  std::vector<scene::MapLine> lines;
  for (int i = 0; i < 2000; ++i) {
    scene::MapLine line{i % 3 == 0 ? "lane_divider" : "road_divider", {}, std::to_string(i)};
    double x = coord(rng), y = coord(rng);
    for (int k = num_points(rng); k > 0; --k, x += step(rng), y += step(rng))
      line.world.emplace_back(x, y);
    lines.push_back(line);
  }
  const MapIndex index({}, lines);
  int hits = 0;
  for (int q = 0; q < 300; ++q) {
    // A rotated 100 m x 60 m window, as a view's.
    const geom::Point2 centre(coord(rng), coord(rng));
    const double a = angle(rng);
    const Eigen::Vector2d u(std::cos(a), std::sin(a)), v(-std::sin(a), std::cos(a));
    const geom::Quad window = {centre - 50 * u - 30 * v, centre + 50 * u - 30 * v,
                               centre + 50 * u + 30 * v, centre - 50 * u + 30 * v};
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (const geom::Point2& p : window) {
      x0 = std::min(x0, p.x()), y0 = std::min(y0, p.y());
      x1 = std::max(x1, p.x()), y1 = std::max(y1, p.y());
    }
    for (const char* layer : {"road_divider", "lane_divider"}) {
      std::vector<std::string> want;
      for (const scene::MapLine& line : lines) {
        if (line.layer != layer) continue;
        double lx0 = 1e300, ly0 = 1e300, lx1 = -1e300, ly1 = -1e300;
        for (const geom::Point2& p : line.world) {
          lx0 = std::min(lx0, p.x()), ly0 = std::min(ly0, p.y());
          lx1 = std::max(lx1, p.x()), ly1 = std::max(ly1, p.y());
        }
        if (lx1 >= x0 && lx0 <= x1 && ly1 >= y0 && ly0 <= y1) want.push_back(line.token);
      }
      std::vector<std::string> got;
      for (const scene::MapLine* line : index.LinesNear(layer, window)) got.push_back(line->token);
      ASSERT_EQ(got, want) << "query " << q << " " << layer;
      hits += static_cast<int>(got.size());
    }
  }
  EXPECT_GT(hits, 1000);  // the windows meet lines, not only empty answers
  EXPECT_TRUE(index.LinesNear("stop_line", geom::Quad{}).empty());
}

}  // namespace
}  // namespace bev::labels
