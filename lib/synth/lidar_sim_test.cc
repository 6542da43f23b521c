#include "synth/lidar_sim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace bev::synth {
namespace {

using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;

geom::Rigid3 SensorAt(double x, double y, double z, double yaw_rad = 0.0) {
  geom::Rigid3 pose = geom::Rigid3::Identity();
  pose.linear() = Eigen::AngleAxisd(yaw_rad, Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = Vector3d(x, y, z);
  return pose;
}

BeamModel OneBeam(double elevation_deg, int azimuth_steps) {
  BeamModel model;
  model.beams = {Beam{elevation_deg * kDeg, 0, 0}};
  model.azimuth_steps = azimuth_steps;
  return model;
}

// Distance from p to the closest face of `box`, and whether p is inside.
double DistanceToSurface(const Box3& box, const Vector3d& p, bool* inside) {
  const Vector3d d = p - box.center_world;
  const double c = std::cos(box.yaw_rad), s = std::sin(box.yaw_rad);
  const Vector3d local(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
  const Vector3d half(0.5 * box.length_m, 0.5 * box.width_m, 0.5 * box.height_m);
  *inside = (local.cwiseAbs() - half).maxCoeff() <= 0;
  return (half - local.cwiseAbs()).cwiseAbs().minCoeff();
}

TEST(CastSweepTest, HandComputedRangesToABoxFaceAndTheGround) {
  const World empty;
  // A 2 x 2 x 3 m box 9 m ahead; the sensor at 1.84 m looks along +x.
  const std::vector<Box3> boxes = {Box3{Vector3d(10, 0, 1.5), 0.0, 2.0, 2.0, 3.0}};
  const std::vector<LidarPoint> level = CastSweep(empty, boxes, SensorAt(0, 0, 1.84), OneBeam(0, 4));
  // Azimuths 0, 90, 180, 270 deg: only the first hits anything (the box face x = 9).
  ASSERT_EQ(level.size(), 1u);
  EXPECT_EQ(level[0].surface, Surface::kBox);
  EXPECT_EQ(level[0].surface_index, 0);
  EXPECT_NEAR(level[0].point_world.x(), 9.0 + 0.002, 1e-12);  // 2 mm inside the face
  EXPECT_NEAR(level[0].point_world.y(), 0.0, 1e-12);
  EXPECT_NEAR(level[0].point_world.z(), 1.84, 1e-12);

  // 10 deg down: the ground at 1.84 / tan(10 deg) = 10.435 m, except at
  // azimuth 0 where the box face (x = 9, height 1.84 - 9 tan 10 = 0.253 m) is first.
  const std::vector<LidarPoint> down = CastSweep(empty, boxes, SensorAt(0, 0, 1.84), OneBeam(-10, 4));
  ASSERT_EQ(down.size(), 4u);
  EXPECT_EQ(down[0].surface, Surface::kBox);
  EXPECT_NEAR(down[0].point_world.z(), 1.84 - 9.0 * std::tan(10 * kDeg), 1e-12);
  const double ground_range_m = 1.84 / std::tan(10 * kDeg);
  for (int i = 1; i < 4; ++i) {
    EXPECT_EQ(down[i].surface, Surface::kGround);
    EXPECT_EQ(down[i].point_world.z(), 0.0);
    EXPECT_NEAR(std::hypot(down[i].point_world.x(), down[i].point_world.y()), ground_range_m, 1e-9);
  }
  // Sensor frame = world minus the sensor offset here.
  EXPECT_NEAR(down[2].point_sensor.x(), -ground_range_m, 1e-9);
  EXPECT_NEAR(down[2].point_sensor.z(), -1.84, 1e-12);
}

TEST(CastSweepTest, NothingIsReturnedFromTheShadowBehindATallBox) {
  const World empty;
  // x in [9, 11], y in [-1, 1], 3 m tall (above the 1.84 m sensor): any ray to a
  // ground point beyond x = 11 with |y / x| < 1/9 crosses the face x = 9 at a
  // height in [0, 1.84] and |y| < 1, so it must stop at the box.
  const std::vector<Box3> boxes = {Box3{Vector3d(10, 0, 1.5), 0.0, 2.0, 2.0, 3.0}};
  BeamModel model = NuScenesBeamModel();
  const std::vector<LidarPoint> points = CastSweep(empty, boxes, SensorAt(0, 0, 1.84), model);
  int on_box = 0, in_shadow = 0;
  for (const LidarPoint& p : points) {
    if (p.surface == Surface::kBox) {
      ++on_box;
      continue;
    }
    const Vector3d& q = p.point_world;
    if (q.x() > 11.0 && std::abs(q.y() / q.x()) < 1.0 / 9.0 - 1e-9) ++in_shadow;
  }
  EXPECT_GT(on_box, 50);
  EXPECT_EQ(in_shadow, 0);
}

class GeneratedSceneTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    world_ = new World(BuildWorld(LocationOptions("boston-seaport"), 21));
    path_ = new EgoPath(PlanEgoPath(*world_, EgoPathOptions{}, 21));
    objects_ = new std::vector<Object>(PlaceObjects(*world_, *path_, ObjectOptions{}, 21));
  }
  static void TearDownTestSuite() {
    delete objects_;
    delete path_;
    delete world_;
  }
  static geom::Rigid3 LidarPose(double t_s) {
    return ToRigid3(EgoPoseAt(*path_, t_s)) * SensorAt(0.94, 0.0, 1.84, -std::numbers::pi / 2);
  }
  static World* world_;
  static EgoPath* path_;
  static std::vector<Object>* objects_;
};
World* GeneratedSceneTest::world_ = nullptr;
EgoPath* GeneratedSceneTest::path_ = nullptr;
std::vector<Object>* GeneratedSceneTest::objects_ = nullptr;

TEST_F(GeneratedSceneTest, EveryReturnLiesOnTheSurfaceItWasCastAgainst) {
  for (const double t : {0.0, 7.5, 15.0}) {
    const std::vector<Box3> boxes = BoxesAt(*objects_, t);
    const geom::Rigid3 pose = LidarPose(t);
    const std::vector<LidarPoint> points = CastSweep(*world_, boxes, pose, NuScenesBeamModel());
    int counts[3] = {0, 0, 0};
    for (const LidarPoint& p : points) {
      ++counts[static_cast<int>(p.surface)];
      EXPECT_LT((pose * p.point_sensor - p.point_world).norm(), 1e-9);
      const double range = (p.point_world - pose.translation()).norm();
      EXPECT_GE(range, 1.0);
      EXPECT_LE(range, 100.0 + 1e-9);
      switch (p.surface) {
        case Surface::kGround:
          EXPECT_EQ(p.point_world.z(), 0.0);
          break;
        case Surface::kBox: {
          bool inside = false;
          const double d = DistanceToSurface(boxes[p.surface_index], p.point_world, &inside);
          EXPECT_TRUE(inside);
          // 2 mm inside the hit face (less near an edge, where another face is closer).
          EXPECT_LE(d, 0.002 + 1e-9);
          EXPECT_GT(d, 0.0);
          break;
        }
        case Surface::kBuilding: {
          const Building& b = world_->buildings[p.surface_index];
          const Eigen::Vector2d q = p.point_world.head<2>();
          double wall = 1e300;
          for (std::size_t i = 0; i < b.footprint.size(); ++i) {
            const Eigen::Vector2d a = b.footprint[i], e = b.footprint[(i + 1) % b.footprint.size()] - a;
            const double u = std::clamp((q - a).dot(e) / e.squaredNorm(), 0.0, 1.0);
            wall = std::min(wall, (a + u * e - q).norm());
          }
          const bool on_roof = std::abs(p.point_world.z() - b.height_m) < 1e-9;
          EXPECT_TRUE(wall < 1e-7 || on_roof) << wall;
          EXPECT_GE(p.point_world.z(), -1e-9);
          EXPECT_LE(p.point_world.z(), b.height_m + 1e-9);
          break;
        }
      }
    }
    // A street scene: ground, objects and walls all seen; ~30 k returns.
    EXPECT_GT(counts[0], 10000);
    EXPECT_GT(counts[1], 200);
    EXPECT_GT(counts[2], 1000);
    EXPECT_GT(points.size(), 20000u);
    EXPECT_LT(points.size(), 34816u);
  }
}

TEST_F(GeneratedSceneTest, CulledSweepAgreesWithBruteForceRays) {
  const double t = 4.0;
  const std::vector<Box3> boxes = BoxesAt(*objects_, t);
  const geom::Rigid3 pose = LidarPose(t);
  BeamModel model = NuScenesBeamModel();
  const std::vector<LidarPoint> points = CastSweep(*world_, boxes, pose, model);
  // Re-cast every ray against every box and building; match the returns in order.
  std::size_t next = 0;
  for (int step = 0; step < model.azimuth_steps; ++step)
    for (const Beam& beam : model.beams) {
      const double az = 2 * std::numbers::pi * step / model.azimuth_steps;
      const Vector3d d = pose.linear() * Vector3d(std::cos(beam.elevation_rad) * std::cos(az),
                                                  std::cos(beam.elevation_rad) * std::sin(az),
                                                  std::sin(beam.elevation_rad));
      const auto hit = CastRay(*world_, boxes, pose.translation(), d, 1.0, 100.0);
      if (!hit) continue;
      ASSERT_LT(next, points.size());
      EXPECT_EQ(points[next].surface, hit->surface);
      EXPECT_EQ(points[next].surface_index, hit->index);
      ++next;
    }
  EXPECT_EQ(next, points.size());
}

TEST(VisibleFractionTest, HiddenBehindATallBoxIsZeroInTheOpenIsOne) {
  const World empty;
  const std::vector<Box3> boxes = {Box3{Vector3d(10, 0, 2.0), 0.0, 1.0, 6.0, 4.0},
                                   Box3{Vector3d(20, 0, 0.8), 0.0, 4.0, 1.8, 1.6},
                                   Box3{Vector3d(-15, 0, 0.8), 0.0, 4.0, 1.8, 1.6}};
  const Vector3d sensor(0, 0, 1.84);
  EXPECT_DOUBLE_EQ(VisibleFraction(empty, boxes, 1, sensor), 0.0);
  EXPECT_DOUBLE_EQ(VisibleFraction(empty, boxes, 2, sensor), 1.0);
  EXPECT_EQ(VisibilityBin(0.0), 1);
  EXPECT_EQ(VisibilityBin(0.5), 2);
  EXPECT_EQ(VisibilityBin(0.7), 3);
  EXPECT_EQ(VisibilityBin(1.0), 4);
}

TEST(BeamModelTest, NuScenesAndArgoverseGeometry) {
  const BeamModel nu = NuScenesBeamModel();
  ASSERT_EQ(nu.beams.size(), 32u);
  EXPECT_NEAR(nu.beams.front().elevation_rad, -30.67 * kDeg, 1e-12);
  EXPECT_NEAR(nu.beams.back().elevation_rad, 10.67 * kDeg, 1e-12);
  EXPECT_EQ(nu.beams.size() * nu.azimuth_steps, 34816u);
  const BeamModel argo = ArgoverseBeamModel();
  ASSERT_EQ(argo.beams.size(), 64u);
  EXPECT_NEAR(argo.beams.front().elevation_rad, -25 * kDeg, 1e-12);
  EXPECT_NEAR(argo.beams.back().elevation_rad, 15 * kDeg, 1e-12);
  int upper = 0;
  for (const Beam& b : argo.beams) {
    EXPECT_GE(b.ring, 0);
    EXPECT_LT(b.ring, 32);
    upper += b.lidar == 0 ? 1 : 0;
  }
  EXPECT_EQ(upper, 32);
}

}  // namespace
}  // namespace bev::synth
