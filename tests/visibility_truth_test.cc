// Measures the default visibility rule against the synthetic world's own
// geometry: a ground cell is truly hidden when the straight line from the
// LiDAR to the cell's centre on the ground hits a box or a building first.
// Nothing here uses the label code's trace; the truth comes from synth's exact
// ray caster.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "geom/bev_frame.h"
#include "labels/label_view.h"
#include "synth/lidar_sim.h"
#include "synth/world.h"

namespace bev {
namespace {

struct Agreement {
  int hidden = 0, hidden_marked_valid = 0;
  int seen = 0, seen_marked_valid = 0;
};

Agreement MeasureFrontCamera(const std::string& location, std::uint64_t seed, double time_s,
                             labels::Semantics semantics) {
  const synth::World world = synth::BuildWorld(synth::LocationOptions(location), seed);
  const synth::EgoPath path = synth::PlanEgoPath(world, {}, seed);
  const std::vector<synth::Object> objects = synth::PlaceObjects(world, path, {}, seed);
  const std::vector<synth::Box3> boxes = synth::BoxesAt(objects, time_s);
  const geom::Rigid3 world_from_ego = synth::ToRigid3(synth::EgoPoseAt(path, time_s));
  geom::Rigid3 ego_from_lidar = geom::Rigid3::Identity();
  ego_from_lidar.translation() = Eigen::Vector3d(0.94, 0.0, 1.84);
  const geom::Rigid3 world_from_lidar = world_from_ego * ego_from_lidar;

  scene::Sample sample;
  for (const synth::LidarPoint& p :
       synth::CastSweep(world, boxes, world_from_lidar, synth::NuScenesBeamModel()))
    sample.sweep.points.push_back(p.point_sensor.cast<float>());
  sample.sweep.world_from_points = world_from_lidar;

  scene::Camera camera;  // a forward camera: x right = -y ego, y down = -z ego, z = x ego
  camera.width_px = 1600;
  camera.height_px = 900;
  camera.intrinsics << 1266, 0, 800, 0, 1266, 450, 0, 0, 1;
  camera.ego_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  camera.ego_from_camera.translation() = Eigen::Vector3d(1.70, 0.0, 1.51);
  camera.world_from_camera = world_from_ego * camera.ego_from_camera;
  sample.cameras.push_back(camera);

  const LayerSet no_layers;      // visibility only: INVALID is bit 0
  labels::LabelContext context;  // no map, no boxes drawn
  context.semantics = semantics;
  context.layers = &no_layers;
  const GridSpec spec;  // the paper's camera grid
  const LabelBits label = labels::LabelCamera(sample, 0, spec, context);
  const int invalid_bit = no_layers.invalid_bit();

  const geom::Affine2 world_from_bev = geom::WorldFromBevAffine(camera.world_from_camera);
  const Eigen::Vector3d origin = world_from_lidar.translation();
  Agreement a;
  for (int row = 0; row < spec.rows; ++row) {
    for (int col = 0; col < spec.cols; ++col) {
      const double x = spec.CenterX(col), z = spec.CenterZ(row);
      if (std::abs(1266.0 * x / z) >= 800.0) continue;  // outside the field of view
      const geom::Point2 ground = world_from_bev(geom::Point2(x, z));
      const Eigen::Vector3d target(ground.x(), ground.y(), 0.0);
      const Eigen::Vector3d ray = target - origin;
      const double range = ray.norm();
      const auto hit = synth::CastRay(world, boxes, origin, ray / range, 0.05, range + 0.05);
      // The ground point itself is the first hit when nothing stands between.
      const bool hidden = !hit || hit->surface != synth::Surface::kGround ||
                          std::abs(hit->range_m - range) > 0.05;
      const bool valid = ((label.at(row, col) >> invalid_bit) & 1) == 0;
      if (hidden) {
        ++a.hidden;
        a.hidden_marked_valid += valid;
      } else {
        ++a.seen;
        a.seen_marked_valid += valid;
      }
    }
  }
  return a;
}

Agreement MeasureScenes(labels::Semantics semantics) {
  Agreement total;
  for (const auto& [location, seed, time_s] :
       {std::tuple{"boston-seaport", 1, 2.0}, {"boston-seaport", 2, 6.0},
        {"singapore-onenorth", 3, 4.0}, {"singapore-onenorth", 4, 9.0}}) {
    const Agreement a = MeasureFrontCamera(location, seed, time_s, semantics);
    total.hidden += a.hidden;
    total.hidden_marked_valid += a.hidden_marked_valid;
    total.seen += a.seen;
    total.seen_marked_valid += a.seen_marked_valid;
  }
  return total;
}

TEST(VisibilityTruthTest, HiddenGroundIsRarelyMarkedVisible) {
  const Agreement ours = MeasureScenes(labels::Semantics::kDefault);
  const Agreement reference = MeasureScenes(labels::Semantics::kRoddick);
  ASSERT_GT(ours.hidden, 500) << "the scenes must contain occluded ground to measure";
  ASSERT_GT(ours.seen, 5000);
  auto rate = [](int part, int whole) { return double(part) / whole; };
  const double false_visible = rate(ours.hidden_marked_valid, ours.hidden);
  const double recall = rate(ours.seen_marked_valid, ours.seen);
  const double reference_false_visible = rate(reference.hidden_marked_valid, reference.hidden);
  std::printf("visibility vs synth geometry (front camera, 4 scenes): %d hidden ground cells, "
              "%d in line of sight of the LiDAR\n"
              "  default: %.1f%% of hidden marked valid, %.1f%% of line-of-sight marked valid\n"
              "  roddick: %.1f%% of hidden marked valid, %.1f%% of line-of-sight marked valid\n",
              ours.hidden, ours.seen, 100 * false_visible, 100 * recall,
              100 * reference_false_visible,
              100 * rate(reference.seen_marked_valid, reference.seen));
  // Ground behind boxes and walls must stay invalid; one sweep of 32 beams
  // cannot see all the open ground, so recall is only required to be useful.
  EXPECT_LT(false_visible, 0.05);
  EXPECT_GT(recall, 0.5);
  // The reason for the default: the reference's max-depth bins let rays over
  // roofs validate the ground hidden behind them.
  EXPECT_LT(false_visible, reference_false_visible);
}

}  // namespace
}  // namespace bev
