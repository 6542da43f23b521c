// Measures the visibility rules against the synthetic world's own geometry: a
// ground cell is truly hidden when the straight line from the LiDAR to the
// cell's centre on the ground hits a box or a building first. Nothing here
// uses the label code's trace; the truth comes from synth's exact ray caster.
// The table it prints is the README's (section "Visibility, measured against
// the generator's own geometry").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <tuple>
#include <vector>

#include "geom/bev_frame.h"
#include "labels/label_view.h"
#include "synth/lidar_sim.h"
#include "synth/world.h"

namespace bev {
namespace {

struct Agreement {
  int hidden = 0, hidden_marked_valid = 0;
  int seen = 0, seen_marked_valid = 0;

  Agreement& operator+=(const Agreement& o) {
    hidden += o.hidden;
    hidden_marked_valid += o.hidden_marked_valid;
    seen += o.seen;
    seen_marked_valid += o.seen_marked_valid;
    return *this;
  }
  double agreement() const {
    return double(hidden - hidden_marked_valid + seen_marked_valid) / (hidden + seen);
  }
  double hidden_valid() const { return double(hidden_marked_valid) / hidden; }
  double seen_invalid() const { return double(seen - seen_marked_valid) / seen; }
};

enum class Sensor { kNuScenes, kArgoverse };

struct Rule {
  const char* name;
  labels::Semantics semantics;
  visibility::VisibilityRule visibility;
  bool boxes = true;  // the sample's annotated boxes (only the shadow rule uses them)
};

constexpr Rule kReference{"reference (--compat roddick)", labels::Semantics::kRoddick,
                          visibility::VisibilityRule::kShadow};
constexpr Rule kGroundTrace{"ground-trace (old default)", labels::Semantics::kDefault,
                            visibility::VisibilityRule::kGroundTrace};
constexpr Rule kShadow{"shadow (default)", labels::Semantics::kDefault,
                       visibility::VisibilityRule::kShadow};
constexpr Rule kShadowReturnsOnly{"shadow, returns only (no annotated boxes)",
                                  labels::Semantics::kDefault, visibility::VisibilityRule::kShadow,
                                  false};
constexpr int kNumRules = 4;

// One LiDAR sweep of `sensor` at scene time `time_s`, in the frame the
// datasets store it: nuScenes in the sensor frame, Argoverse in the ego frame
// (two stacked lidars, origin the upper one).
scene::Sweep CastDatasetSweep(const synth::World& world, const synth::EgoPath& path,
                              const std::vector<synth::Object>& objects, double time_s,
                              Sensor sensor) {
  const std::vector<synth::Box3> boxes = synth::BoxesAt(objects, time_s);
  const geom::Rigid3 world_from_ego = synth::ToRigid3(synth::EgoPoseAt(path, time_s));
  scene::Sweep sweep;
  sweep.timestamp = static_cast<std::int64_t>(time_s * 1e6);
  if (sensor == Sensor::kNuScenes) {
    geom::Rigid3 ego_from_lidar = geom::Rigid3::Identity();
    ego_from_lidar.translation() = Eigen::Vector3d(0.94, 0.0, 1.84);
    const geom::Rigid3 world_from_lidar = world_from_ego * ego_from_lidar;
    for (const synth::LidarPoint& p :
         synth::CastSweep(world, boxes, world_from_lidar, synth::NuScenesBeamModel()))
      sweep.points.push_back(p.point_sensor.cast<float>());
    sweep.world_from_points = world_from_lidar;
    return sweep;
  }
  const synth::BeamModel model = synth::ArgoverseBeamModel();
  for (int lidar = 0; lidar < 2; ++lidar) {
    synth::BeamModel one = model;
    one.beams.clear();
    for (const synth::Beam& b : model.beams)
      if (b.lidar == lidar) one.beams.push_back(b);
    geom::Rigid3 ego_from_lidar = geom::Rigid3::Identity();
    ego_from_lidar.translation() = Eigen::Vector3d(1.35, 0.0, lidar == 0 ? 1.57 : 1.48);
    for (const synth::LidarPoint& p :
         synth::CastSweep(world, boxes, world_from_ego * ego_from_lidar, one))
      sweep.points.push_back((ego_from_lidar * p.point_sensor).cast<float>());
  }
  sweep.world_from_points = world_from_ego;
  sweep.origin_in_points = Eigen::Vector3d(1.35, 0.0, 1.57);
  return sweep;
}

// One scene's sample at `time_s` with `previous` earlier sweeps (20 Hz
// nuScenes, 10 Hz Argoverse), the annotated boxes and a forward camera.
scene::Sample MakeSample(const synth::World& world, const synth::EgoPath& path,
                         const std::vector<synth::Object>& objects, double time_s, Sensor sensor,
                         int previous) {
  scene::Sample sample;
  sample.sweep = CastDatasetSweep(world, path, objects, time_s, sensor);
  const double period_s = sensor == Sensor::kNuScenes ? 0.05 : 0.1;
  for (int i = 1; i <= previous; ++i)
    sample.previous_sweeps.push_back(
        CastDatasetSweep(world, path, objects, time_s - i * period_s, sensor));
  for (const synth::Box3& b : synth::BoxesAt(objects, time_s)) {
    scene::Box box;
    box.center_world = b.center_world;
    box.world_from_box_rotation =
        Eigen::AngleAxisd(b.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    box.length_m = b.length_m;
    box.width_m = b.width_m;
    box.height_m = b.height_m;
    box.category = "movable_object.debris";  // in no layer, dropped (kDrop): only INVALID is measured
    sample.boxes.push_back(box);
  }
  const geom::Rigid3 world_from_ego = synth::ToRigid3(synth::EgoPoseAt(path, time_s));
  scene::Camera camera;  // a forward camera: x right = -y ego, y down = -z ego, z = x ego
  const bool nu = sensor == Sensor::kNuScenes;
  camera.width_px = nu ? 1600 : 1920;
  camera.height_px = nu ? 900 : 1200;
  const double f = nu ? 1266 : 1400;
  camera.intrinsics << f, 0, camera.width_px / 2.0, 0, f, camera.height_px / 2.0, 0, 0, 1;
  camera.ego_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  camera.ego_from_camera.translation() = Eigen::Vector3d(1.70, 0.0, 1.51);
  camera.world_from_camera = world_from_ego * camera.ego_from_camera;
  sample.cameras.push_back(camera);
  return sample;
}

// Truth per camera cell (inside the field of view): 1 hidden, 0 seen, -1 outside.
std::vector<int> TruthOf(const synth::World& world, const std::vector<synth::Box3>& boxes,
                         const scene::Sample& sample, const GridSpec& spec) {
  const scene::Camera& camera = sample.cameras[0];
  const geom::Affine2 world_from_bev = geom::WorldFromBevAffine(camera.world_from_camera);
  const Eigen::Vector3d origin = sample.sweep.world_from_points * sample.sweep.origin_in_points;
  const double f = camera.intrinsics(0, 0), cx = camera.intrinsics(0, 2);
  std::vector<int> truth(static_cast<std::size_t>(spec.rows) * spec.cols, -1);
  for (int row = 0; row < spec.rows; ++row)
    for (int col = 0; col < spec.cols; ++col) {
      const double x = spec.CenterX(col), z = spec.CenterZ(row);
      if (std::abs(f * x / z) >= cx) continue;  // outside the field of view
      const geom::Point2 ground = world_from_bev(geom::Point2(x, z));
      const Eigen::Vector3d ray = Eigen::Vector3d(ground.x(), ground.y(), 0.0) - origin;
      const double range = ray.norm();
      const auto hit = synth::CastRay(world, boxes, origin, ray / range, 0.05, range + 0.05);
      // The ground point itself is the first hit when nothing stands between.
      truth[static_cast<std::size_t>(row) * spec.cols + col] =
          !hit || hit->surface != synth::Surface::kGround || std::abs(hit->range_m - range) > 0.05;
    }
  return truth;
}

Agreement Compare(const std::vector<int>& truth, const LabelBits& label, int invalid_bit) {
  Agreement a;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (truth[i] < 0) continue;
    const bool valid = ((label.data()[i] >> invalid_bit) & 1) == 0;
    if (truth[i] == 1) {
      ++a.hidden;
      a.hidden_marked_valid += valid;
    } else {
      ++a.seen;
      a.seen_marked_valid += valid;
    }
  }
  return a;
}

// Per rule, one sweep and N sweeps, over four scenes of `sensor`.
struct Measured {
  Agreement one[kNumRules], many[kNumRules];  // kReference, kGroundTrace, kShadow, kShadowReturnsOnly
  int shadow_accumulation_removed = 0;  // cells valid with one sweep, invalid with N
};

Measured MeasureScenes(Sensor sensor, int previous_sweeps) {
  const Rule rules[kNumRules] = {kReference, kGroundTrace, kShadow, kShadowReturnsOnly};
  Measured m;
  const bool nu = sensor == Sensor::kNuScenes;
  for (const auto& [location, seed, time_s] :
       {std::tuple{nu ? "boston-seaport" : "PIT", 1, 2.0}, {nu ? "boston-seaport" : "PIT", 2, 6.0},
        {nu ? "singapore-onenorth" : "MIA", 3, 4.0}, {nu ? "singapore-onenorth" : "MIA", 4, 9.0}}) {
    const synth::World world = synth::BuildWorld(synth::LocationOptions(location), seed);
    const synth::EgoPath path = synth::PlanEgoPath(world, {}, seed);
    const std::vector<synth::Object> objects = synth::PlaceObjects(world, path, {}, seed);
    const scene::Sample sample = MakeSample(world, path, objects, time_s, sensor, previous_sweeps);
    scene::Sample without_boxes = sample;
    without_boxes.boxes.clear();
    const LayerSet no_layers;      // visibility only: INVALID is bit 0, no box is drawn
    labels::LabelContext context;  // no map
    context.layers = &no_layers;
    context.unmapped = labels::UnmappedPolicy::kDrop;
    const GridSpec grid;  // the paper's camera grid
    context.num_previous_sweeps = previous_sweeps;
    const std::vector<int> truth =
        TruthOf(world, synth::BoxesAt(objects, time_s), sample, grid);
    const int invalid_bit = no_layers.invalid_bit();
    LabelBits shadow_one(grid, 0), shadow_many(grid, 0);
    for (int r = 0; r < kNumRules; ++r) {
      context.semantics = rules[r].semantics;
      context.trace.rule = rules[r].visibility;
      for (const int n : {0, previous_sweeps}) {
        // The reference uses one sweep whatever is asked.
        context.num_previous_sweeps = rules[r].semantics == labels::Semantics::kRoddick ? 0 : n;
        const LabelBits label =
            labels::LabelCamera(rules[r].boxes ? sample : without_boxes, 0, grid, context);
        (n == 0 ? m.one : m.many)[r] += Compare(truth, label, invalid_bit);
        if (r == 2) (n == 0 ? shadow_one : shadow_many) = label;
      }
    }
    for (std::size_t i = 0; i < shadow_one.size(); ++i)
      m.shadow_accumulation_removed += ((shadow_one.data()[i] >> invalid_bit) & 1) == 0 &&
                                       ((shadow_many.data()[i] >> invalid_bit) & 1) == 1;
  }
  return m;
}

void Print(const char* dataset, int previous_sweeps, const Measured& m) {
  const char* names[kNumRules] = {kReference.name, kGroundTrace.name, kShadow.name,
                                  kShadowReturnsOnly.name};
  std::printf("%s, front camera, 4 scenes: %d hidden ground cells, %d in line of sight\n", dataset,
              m.one[0].hidden, m.one[0].seen);
  std::printf("| rule | sweeps | agreement | hidden marked valid | visible marked INVALID |\n");
  for (int r = 0; r < kNumRules; ++r)
    for (int k = 0; k < 2; ++k) {
      const Agreement& a = k == 0 ? m.one[r] : m.many[r];
      if (r == 0 && k == 1) continue;  // the reference has no accumulation
      std::printf("| %s | %d | %.3f | %.1f %% | %.1f %% |\n", names[r], k == 0 ? 1 : previous_sweeps + 1,
                  a.agreement(), 100 * a.hidden_valid(), 100 * a.seen_invalid());
    }
}

TEST(VisibilityTruthTest, NuScenesShadowRuleAgreesWithGeometry) {
  constexpr int kPrevious = 9;  // --lidar-sweeps 9: 0.45 s of 20 Hz sweeps
  const Measured m = MeasureScenes(Sensor::kNuScenes, kPrevious);
  Print("nuScenes-style 32-beam LiDAR", kPrevious, m);
  ASSERT_GT(m.one[2].hidden, 500) << "the scenes must contain occluded ground to measure";
  ASSERT_GT(m.one[2].seen, 5000);
  EXPECT_GE(m.one[2].agreement(), 0.95);
  EXPECT_LE(m.one[2].hidden_valid(), 0.03);
  // Accumulation only adds cells, and never ones the keyframe hides.
  EXPECT_EQ(m.shadow_accumulation_removed, 0);
  EXPECT_GE(m.many[2].agreement(), m.one[2].agreement());
  EXPECT_LE(m.many[2].hidden_valid(), m.one[2].hidden_valid() + 1e-9);
  // Better than the rule before and the reference.
  EXPECT_GT(m.one[2].agreement(), m.one[1].agreement());
  EXPECT_GT(m.one[2].agreement(), m.one[0].agreement());
  EXPECT_LT(m.one[2].hidden_valid(), m.one[0].hidden_valid());
  // The returns alone already do most of it (the boxes are the same geometry
  // as the truth here, so they are not all of the story).
  EXPECT_GE(m.one[3].agreement(), 0.95);
}

TEST(VisibilityTruthTest, ArgoverseShadowRuleAgreesWithGeometry) {
  constexpr int kPrevious = 4;  // 0.4 s of 10 Hz sweeps
  const Measured m = MeasureScenes(Sensor::kArgoverse, kPrevious);
  Print("Argoverse-style 64-beam LiDAR", kPrevious, m);
  ASSERT_GT(m.one[2].hidden, 500);
  ASSERT_GT(m.one[2].seen, 5000);
  EXPECT_GE(m.one[2].agreement(), 0.98);
  EXPECT_LE(m.one[2].hidden_valid(), 0.03);
  EXPECT_EQ(m.shadow_accumulation_removed, 0);
  EXPECT_GE(m.many[2].agreement(), m.one[2].agreement());
  EXPECT_GT(m.one[2].agreement(), m.one[0].agreement());
}

}  // namespace
}  // namespace bev
