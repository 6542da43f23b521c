// Measures the visibility rules against the synthetic world's own geometry: a
// ground cell is truly hidden when the straight line from the LiDAR to the
// cell's centre on the ground hits a box or a building first. Nothing here
// uses the label code's trace; the truth comes from synth's exact ray caster.
// The table it prints is the README's (section "Visibility, measured against
// the generator's own geometry").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <iterator>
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
  bool boxes = true;   // the sample's annotated boxes (only the shadow rule uses them)
  bool spread = true;  // false: shadow_spread_bins = 0, the shadow rule before the bin spread
};

// Measured in this order (Measured's arrays).
constexpr Rule kRules[] = {
    {"reference (--compat roddick)", labels::Semantics::kRoddick, visibility::VisibilityRule::kShadow},
    {"ground-trace (old default)", labels::Semantics::kDefault, visibility::VisibilityRule::kGroundTrace},
    {"shadow (default)", labels::Semantics::kDefault, visibility::VisibilityRule::kShadow},
    {"shadow, returns only (no annotated boxes)", labels::Semantics::kDefault,
     visibility::VisibilityRule::kShadow, false},
    {"shadow before the bin spread", labels::Semantics::kDefault, visibility::VisibilityRule::kShadow,
     true, false},
    {"shadow before the bin spread, returns only", labels::Semantics::kDefault,
     visibility::VisibilityRule::kShadow, false, false},
};
enum RuleIndex { kReference, kGroundTrace, kShadow, kReturnsOnly, kShadowBefore, kReturnsOnlyBefore };
constexpr int kNumRules = std::size(kRules);

// One LiDAR sweep of `sensor` at scene time `time_s`, in the frame the
// datasets store it: nuScenes in the sensor frame, Argoverse in the ego frame
// (two stacked lidars, origin the upper one, as the synthetic writer places them).
// box_hits (when given): per box of BoxesAt(objects, time_s), how many of the
// sweep's rays ended on it (the simulator's own record of what it hit).
scene::Sweep CastDatasetSweep(const synth::World& world, const synth::EgoPath& path,
                              const std::vector<synth::Object>& objects, double time_s,
                              Sensor sensor, std::vector<int>* box_hits = nullptr) {
  const std::vector<synth::Box3> boxes = synth::BoxesAt(objects, time_s);
  const geom::Rigid3 world_from_ego = synth::ToRigid3(synth::EgoPoseAt(path, time_s));
  scene::Sweep sweep;
  sweep.timestamp = static_cast<std::int64_t>(time_s * 1e6);
  if (box_hits != nullptr) box_hits->assign(boxes.size(), 0);
  const auto count_hit = [&](const synth::LidarPoint& p) {
    if (box_hits != nullptr && p.surface == synth::Surface::kBox) ++(*box_hits)[p.surface_index];
  };
  if (sensor == Sensor::kNuScenes) {
    geom::Rigid3 ego_from_lidar = geom::Rigid3::Identity();
    ego_from_lidar.translation() = Eigen::Vector3d(0.94, 0.0, 1.84);
    const geom::Rigid3 world_from_lidar = world_from_ego * ego_from_lidar;
    for (const synth::LidarPoint& p :
         synth::CastSweep(world, boxes, world_from_lidar, synth::NuScenesBeamModel())) {
      sweep.points.push_back(p.point_sensor.cast<float>());
      count_hit(p);
    }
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
    // Where `bevforge synth argoverse` mounts them: 2 mm apart sideways, so
    // a column's returns from the two need not share an azimuth bin.
    ego_from_lidar.translation() =
        lidar == 0 ? Eigen::Vector3d(1.35, -0.004, 1.57) : Eigen::Vector3d(1.35, -0.002, 1.48);
    for (const synth::LidarPoint& p :
         synth::CastSweep(world, boxes, world_from_ego * ego_from_lidar, one)) {
      sweep.points.push_back((ego_from_lidar * p.point_sensor).cast<float>());
      count_hit(p);
    }
  }
  sweep.world_from_points = world_from_ego;
  sweep.origin_in_points = Eigen::Vector3d(1.35, -0.004, 1.57);
  return sweep;
}

// One scene's sample at `time_s` with `previous` earlier sweeps (20 Hz
// nuScenes, 10 Hz Argoverse), the annotated boxes and a forward camera. A
// box's num_lidar_points is the keyframe rays that ended on it for nuScenes
// (its num_lidar_pts), unknown for Argoverse (the labels then look for
// returns inside the box); *box_hits gets those counts for both.
scene::Sample MakeSample(const synth::World& world, const synth::EgoPath& path,
                         const std::vector<synth::Object>& objects, double time_s, Sensor sensor,
                         int previous, std::vector<int>* box_hits = nullptr) {
  scene::Sample sample;
  std::vector<int> hits;
  sample.sweep = CastDatasetSweep(world, path, objects, time_s, sensor, &hits);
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
    box.num_lidar_points = sensor == Sensor::kNuScenes ? hits[sample.boxes.size()] : -1;
    sample.boxes.push_back(box);
  }
  if (box_hits != nullptr) *box_hits = hits;
  const geom::Rigid3 world_from_ego = synth::ToRigid3(synth::EgoPoseAt(path, time_s));
  sample.world_from_ego = world_from_ego;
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

// The 360-degree ego grid of `--preset lss`: 200 x 200 cells of 0.5 m around the ego.
constexpr geom::GroundGrid kEgoGrid{-50, 50, -50, 50, 0.5};

// Truth per ego-grid cell: 1 hidden, 0 seen. Line of sight (*line_of_sight):
// the straight line from the keyframe LiDAR to the cell's centre on the
// ground meets nothing first. Observed (*observed): in line of sight, or the
// centre lies in the footprint of a box the keyframe's rays hit (box_hits:
// the labels' objects-hit-observed rule, the cell holds an object that was
// seen though the ground under it was not).
void EgoTruthOf(const synth::World& world, const std::vector<synth::Box3>& boxes,
                const std::vector<int>& box_hits, const scene::Sample& sample, const geom::View& view,
                std::vector<int>* line_of_sight, std::vector<int>* observed) {
  const GridSpec& spec = view.grid;
  const Eigen::Vector3d origin = sample.sweep.world_from_points * sample.sweep.origin_in_points;
  line_of_sight->assign(static_cast<std::size_t>(spec.rows) * spec.cols, -1);
  observed->assign(line_of_sight->size(), -1);
  for (int row = 0; row < spec.rows; ++row)
    for (int col = 0; col < spec.cols; ++col) {
      const geom::Point2 ground = view.world_from_plane(geom::Point2(spec.CenterX(col), spec.CenterZ(row)));
      bool on_seen_object = false;
      for (std::size_t b = 0; b < boxes.size() && !on_seen_object; ++b) {
        if (box_hits[b] == 0) continue;
        const synth::Box3& box = boxes[b];
        const Eigen::Vector2d d = ground - box.center_world.head<2>();
        const double c = std::cos(box.yaw_rad), s = std::sin(box.yaw_rad);
        on_seen_object = std::abs(c * d.x() + s * d.y()) <= 0.5 * box.length_m &&
                         std::abs(-s * d.x() + c * d.y()) <= 0.5 * box.width_m;
      }
      const Eigen::Vector3d ray = Eigen::Vector3d(ground.x(), ground.y(), 0.0) - origin;
      const double range = ray.norm();
      const auto hit = synth::CastRay(world, boxes, origin, ray / range, 0.05, range + 0.05);
      const bool hidden =
          !hit || hit->surface != synth::Surface::kGround || std::abs(hit->range_m - range) > 0.05;
      const std::size_t i = static_cast<std::size_t>(row) * spec.cols + col;
      (*line_of_sight)[i] = hidden;
      (*observed)[i] = hidden && !on_seen_object;
    }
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
  Agreement one[kNumRules], many[kNumRules];  // per kRules
  // The same rules on the ego grid (labelled as `--preset lss` does, boxes
  // drawn so that the objects-hit-observed rule applies); [0] unused (the
  // reference has camera labels only). The returns-only rows are compared
  // with the line of sight alone (no annotations, no object seen).
  Agreement ego_one[kNumRules], ego_many[kNumRules];
  int shadow_accumulation_removed = 0;  // cells valid with one sweep, invalid with N
};

Measured MeasureScenes(Sensor sensor, int previous_sweeps) {
  Measured m;
  const bool nu = sensor == Sensor::kNuScenes;
  for (const auto& [location, seed, time_s] :
       {std::tuple{nu ? "boston-seaport" : "PIT", 1, 2.0}, {nu ? "boston-seaport" : "PIT", 2, 6.0},
        {nu ? "singapore-onenorth" : "MIA", 3, 4.0}, {nu ? "singapore-onenorth" : "MIA", 4, 9.0}}) {
    const synth::World world = synth::BuildWorld(synth::LocationOptions(location), seed);
    const synth::EgoPath path = synth::PlanEgoPath(world, {}, seed);
    const std::vector<synth::Object> objects = synth::PlaceObjects(world, path, {}, seed);
    std::vector<int> box_hits;
    const scene::Sample sample =
        MakeSample(world, path, objects, time_s, sensor, previous_sweeps, &box_hits);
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
      context.semantics = kRules[r].semantics;
      context.trace.rule = kRules[r].visibility;
      if (!kRules[r].spread) context.trace.shadow_spread_bins = 0;
      for (const int n : {0, previous_sweeps}) {
        // The reference uses one sweep whatever is asked.
        context.num_previous_sweeps = kRules[r].semantics == labels::Semantics::kRoddick ? 0 : n;
        const LabelBits label =
            labels::LabelCamera(kRules[r].boxes ? sample : without_boxes, 0, grid, context);
        (n == 0 ? m.one : m.many)[r] += Compare(truth, label, invalid_bit);
        if (r == kShadow) (n == 0 ? shadow_one : shadow_many) = label;
      }
      context.trace.shadow_spread_bins = visibility::TraceOptions{}.shadow_spread_bins;
    }
    for (std::size_t i = 0; i < shadow_one.size(); ++i)
      m.shadow_accumulation_removed += ((shadow_one.data()[i] >> invalid_bit) & 1) == 0 &&
                                       ((shadow_many.data()[i] >> invalid_bit) & 1) == 1;

    // The ego grid: every box drawn into one layer, so a box the keyframe hit
    // is observed as the labels make it.
    LayerSet objects_layer;
    LayerSources every_box;
    every_box.boxes = {"*"};
    objects_layer.layers.push_back({"object", every_box});
    labels::LabelContext ego_context;
    ego_context.layers = &objects_layer;
    const geom::View views[] = {labels::GroundViewOf(sample, geom::ViewFrame::kEgo, kEgoGrid)};
    std::vector<int> line_of_sight, observed;
    EgoTruthOf(world, synth::BoxesAt(objects, time_s), box_hits, sample, views[0], &line_of_sight,
               &observed);
    for (int r = kGroundTrace; r < kNumRules; ++r) {
      ego_context.trace.rule = kRules[r].visibility;
      ego_context.trace.shadow_spread_bins =
          kRules[r].spread ? visibility::TraceOptions{}.shadow_spread_bins : 0;
      for (const int n : {0, previous_sweeps}) {
        ego_context.num_previous_sweeps = n;
        labels::LabelStats stats;
        const labels::SampleLabeler labeler(kRules[r].boxes ? sample : without_boxes, ego_context,
                                            views, &stats);
        const LabelBits label = labeler.Label<std::uint16_t>(0, -1);
        // Without annotations there is no object to have seen: line of sight.
        (n == 0 ? m.ego_one : m.ego_many)[r] +=
            Compare(kRules[r].boxes ? observed : line_of_sight, label, objects_layer.invalid_bit());
      }
    }
  }
  return m;
}

void PrintRows(const Agreement* one, const Agreement* many, int first_rule, int previous_sweeps) {
  std::printf("| rule | sweeps | agreement | hidden marked valid | visible marked INVALID |\n");
  for (int r = first_rule; r < kNumRules; ++r)
    for (int k = 0; k < 2; ++k) {
      if (r == kReference && k == 1) continue;  // the reference has no accumulation
      const Agreement& a = k == 0 ? one[r] : many[r];
      std::printf("| %s | %d | %.3f | %.1f %% | %.1f %% |\n", kRules[r].name,
                  k == 0 ? 1 : previous_sweeps + 1, a.agreement(), 100 * a.hidden_valid(),
                  100 * a.seen_invalid());
    }
}

void Print(const char* dataset, int previous_sweeps, const Measured& m) {
  std::printf("%s, front camera, 4 scenes: %d hidden ground cells, %d in line of sight\n", dataset,
              m.one[kReference].hidden, m.one[kReference].seen);
  PrintRows(m.one, m.many, kReference, previous_sweeps);
  std::printf("%s, 360-degree ego grid (200 x 200 at 0.5 m), 4 scenes: %d hidden, %d observed "
              "(%d in line of sight)\n",
              dataset, m.ego_one[kShadow].hidden, m.ego_one[kShadow].seen, m.ego_one[kReturnsOnly].seen);
  PrintRows(m.ego_one, m.ego_many, kGroundTrace, previous_sweeps);
}

// Bounds: the goal of issue 16 (agreement >= 0.95 and <= 3 % of hidden cells
// marked valid on one nuScenes sweep, >= 0.98 on Argoverse), asserted for the
// default labels in a front camera and on the 360-degree ego grid, and for the
// LiDAR returns alone (what unannotated obstacles and walls get: a trainer
// needs the same there). Measured against the bounds (README table): 0.988
// and 1.1 % for nuScenes' returns alone, 0.995 and 0.4 % for Argoverse's.
TEST(VisibilityTruthTest, NuScenesShadowRuleAgreesWithGeometry) {
  constexpr int kPrevious = 9;  // --lidar-sweeps 9: 0.45 s of 20 Hz sweeps
  const Measured m = MeasureScenes(Sensor::kNuScenes, kPrevious);
  Print("nuScenes-style 32-beam LiDAR", kPrevious, m);
  ASSERT_GT(m.one[kShadow].hidden, 500) << "the scenes must contain occluded ground to measure";
  ASSERT_GT(m.one[kShadow].seen, 5000);
  EXPECT_GE(m.one[kShadow].agreement(), 0.95);
  EXPECT_LE(m.one[kShadow].hidden_valid(), 0.03);
  // Accumulation only adds cells, and never ones the keyframe hides.
  EXPECT_EQ(m.shadow_accumulation_removed, 0);
  EXPECT_GE(m.many[kShadow].agreement(), m.one[kShadow].agreement());
  EXPECT_LE(m.many[kShadow].hidden_valid(), m.one[kShadow].hidden_valid() + 1e-9);
  // Better than the rule before and the reference.
  EXPECT_GT(m.one[kShadow].agreement(), m.one[kGroundTrace].agreement());
  EXPECT_GT(m.one[kShadow].agreement(), m.one[kReference].agreement());
  EXPECT_LT(m.one[kShadow].hidden_valid(), m.one[kReference].hidden_valid());
  // The returns alone meet the same goal (the boxes are the same geometry as
  // the truth here, so they are not all of the story).
  EXPECT_GE(m.one[kReturnsOnly].agreement(), 0.95);
  EXPECT_LE(m.one[kReturnsOnly].hidden_valid(), 0.03);
  // The 360-degree ego grid, at the label level.
  ASSERT_GT(m.ego_one[kShadow].hidden, 5000);
  ASSERT_GT(m.ego_one[kShadow].seen, 5000);
  EXPECT_GE(m.ego_one[kShadow].agreement(), 0.95);
  EXPECT_LE(m.ego_one[kShadow].hidden_valid(), 0.03);
  EXPECT_GE(m.ego_many[kShadow].agreement(), m.ego_one[kShadow].agreement());
  EXPECT_GE(m.ego_one[kReturnsOnly].agreement(), 0.95);
  EXPECT_LE(m.ego_one[kReturnsOnly].hidden_valid(), 0.03);
  // The bin spread removes the radial stripes of ground marked seen behind
  // walls (a bin holding only a column's lower returns).
  EXPECT_LT(m.ego_one[kShadow].hidden_valid(), m.ego_one[kShadowBefore].hidden_valid());
  EXPECT_GT(m.ego_one[kShadow].agreement(), m.ego_one[kShadowBefore].agreement());
  EXPECT_GT(m.one[kReturnsOnly].agreement(), m.one[kReturnsOnlyBefore].agreement());
}

TEST(VisibilityTruthTest, ArgoverseShadowRuleAgreesWithGeometry) {
  constexpr int kPrevious = 4;  // 0.4 s of 10 Hz sweeps
  const Measured m = MeasureScenes(Sensor::kArgoverse, kPrevious);
  Print("Argoverse-style 64-beam LiDAR", kPrevious, m);
  ASSERT_GT(m.one[kShadow].hidden, 500);
  ASSERT_GT(m.one[kShadow].seen, 5000);
  EXPECT_GE(m.one[kShadow].agreement(), 0.98);
  EXPECT_LE(m.one[kShadow].hidden_valid(), 0.03);
  EXPECT_EQ(m.shadow_accumulation_removed, 0);
  EXPECT_GE(m.many[kShadow].agreement(), m.one[kShadow].agreement());
  EXPECT_GT(m.one[kShadow].agreement(), m.one[kReference].agreement());
  EXPECT_GE(m.one[kReturnsOnly].agreement(), 0.98);
  EXPECT_LE(m.one[kReturnsOnly].hidden_valid(), 0.03);
  ASSERT_GT(m.ego_one[kShadow].hidden, 5000);
  ASSERT_GT(m.ego_one[kShadow].seen, 5000);
  EXPECT_GE(m.ego_one[kShadow].agreement(), 0.98);
  EXPECT_LE(m.ego_one[kShadow].hidden_valid(), 0.03);
  EXPECT_GE(m.ego_many[kShadow].agreement(), m.ego_one[kShadow].agreement());
  EXPECT_LE(m.ego_one[kReturnsOnly].hidden_valid(), 0.03);
  // The two lidars' returns of a column fall in different bins: the spread.
  EXPECT_LT(m.ego_one[kShadow].hidden_valid(), m.ego_one[kShadowBefore].hidden_valid());
  EXPECT_GT(m.one[kReturnsOnly].agreement(), m.one[kReturnsOnlyBefore].agreement());
}

}  // namespace
}  // namespace bev
