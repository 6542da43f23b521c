#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "labels/label_view.h"
#include "labels/map_vectors.h"

namespace bev::labels {
namespace {

// A realistic sample: a nuScenes-like rig (6 cameras, 1600 px wide, fu 1266)
// at world (500, 300), a 32-beam sweep of ~34.7 k returns (ground and walls
// 15..45 m away), 50 boxes within 40 m, and a map of a 400 m x 400 m block
// area: 600 concave (lobed) drivable / walkway polygons of 40..400 vertices,
// of which the 6 camera windows meet a few hundred in all.
struct Scene {
  scene::Sample sample;
  std::vector<scene::MapPolygon> polygons;
  std::unique_ptr<MapIndex> index;
  LayerSet paper_layers;  // the 14 of layersets/nuscenes-pon.json
  LayerSet lss_layers;    // the 6 of layersets/nuscenes-lss.json
};

constexpr const char* kCategories[10] = {
    "vehicle.car",       "vehicle.truck", "vehicle.bus.rigid", "vehicle.trailer",
    "vehicle.construction", "human.pedestrian.adult", "vehicle.motorcycle",
    "vehicle.bicycle", "movable_object.trafficcone", "movable_object.barrier"};

LayerSet PaperLayers() {
  LayerSet set;
  for (const char* map : {"drivable_area", "ped_crossing", "walkway", "carpark_area"})
    set.layers.push_back({map, {.map_polygons = {map}}});
  for (const char* category : kCategories) set.layers.push_back({category, {.boxes = {category}}});
  return set;
}

LayerSet LssLayers() {
  LayerSet set;
  set.layers = {{"vehicle", {.boxes = {"vehicle.*"}}},
                {"pedestrian", {.boxes = {"human.pedestrian.*"}}}};
  for (const char* map : {"drivable_area", "ped_crossing", "walkway", "carpark_area"})
    set.layers.push_back({map, {.map_polygons = {map}}});
  return set;
}

Scene MakeScene() {
  Scene s;
  std::mt19937 rng(42);
  const Eigen::Vector3d ego(500, 300, 0);
  const double ego_yaw = 0.3;
  const Eigen::Matrix3d world_from_ego =
      Eigen::AngleAxisd(ego_yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double yaws_deg[6] = {0, 55, -55, 110, -110, 180};
  for (double yaw_deg : yaws_deg) {
    scene::Camera camera;
    camera.width_px = 1600;
    camera.height_px = 900;
    camera.intrinsics << 1266, 0, 816, 0, 1266, 491, 0, 0, 1;
    Eigen::Matrix3d optical;  // camera axes in the ego frame, looking along ego +x
    optical << 0, 0, 1, -1, 0, 0, 0, -1, 0;
    const Eigen::Matrix3d ego_from_camera =
        Eigen::AngleAxisd(yaw_deg * std::numbers::pi / 180, Eigen::Vector3d::UnitZ())
            .toRotationMatrix() *
        optical;
    camera.world_from_camera.linear() = world_from_ego * ego_from_camera;
    camera.world_from_camera.translation() = ego + world_from_ego * Eigen::Vector3d(1.0, 0, 1.5);
    s.sample.cameras.push_back(camera);
  }
  // Sweep in the LiDAR frame, LiDAR 1.84 m above the ego origin.
  std::uniform_real_distribution<double> wall(15, 45);
  constexpr int kAzimuths = 1085;
  for (int a = 0; a < kAzimuths; ++a) {
    const double az = 2 * std::numbers::pi * a / kAzimuths;
    const double wall_range = wall(rng);
    for (int b = 0; b < 32; ++b) {
      const double el = (-30.0 + 40.0 * b / 31) * std::numbers::pi / 180;
      const double range = el < 0 ? std::min(wall_range, 1.84 / std::tan(-el)) : wall_range;
      s.sample.sweep.points.emplace_back(static_cast<float>(range * std::cos(az)),
                                         static_cast<float>(range * std::sin(az)),
                                         static_cast<float>(range * std::tan(el)));
    }
  }
  s.sample.sweep.world_from_points.linear() = world_from_ego;
  s.sample.sweep.world_from_points.translation() = ego + Eigen::Vector3d(0, 0, 1.84);
  std::uniform_real_distribution<double> unit(0, 1);
  for (int i = 0; i < 50; ++i) {
    scene::Box box;
    const double r = 3 + 37 * unit(rng), a = 2 * std::numbers::pi * unit(rng);
    box.center_world = ego + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0.8);
    box.world_from_box_rotation =
        Eigen::AngleAxisd(2 * std::numbers::pi * unit(rng), Eigen::Vector3d::UnitZ())
            .toRotationMatrix();
    box.length_m = 4.5;
    box.width_m = 1.9;
    box.height_m = 1.6;
    box.category = i % 10 == 9 ? "animal" : kCategories[i % 10];
    s.sample.boxes.push_back(box);
  }
  // Star-shaped concave polygons with many vertices over the block area.
  for (int i = 0; i < 600; ++i) {
    scene::MapPolygon p;
    p.layer = i % 3 == 0 ? "walkway" : "drivable_area";
    const Eigen::Vector2d centre(300 + 400 * unit(rng), 100 + 400 * unit(rng));
    const double radius = 10 + 30 * unit(rng);
    const int n = 40 + static_cast<int>(360 * unit(rng));
    // Smooth lobes (real outlines are smooth at the vertex scale), concave.
    const double phase = 2 * std::numbers::pi * unit(rng);
    const int lobes = 3 + static_cast<int>(5 * unit(rng));
    for (int k = 0; k < n; ++k) {
      const double a = 2 * std::numbers::pi * k / n;
      const double rr =
          radius * (0.75 + 0.25 * std::sin(lobes * a + phase)) * (0.98 + 0.02 * unit(rng));
      p.world.exterior.emplace_back(centre.x() + rr * std::cos(a), centre.y() + rr * std::sin(a));
    }
    s.polygons.push_back(std::move(p));
  }
  s.index = std::make_unique<MapIndex>(s.polygons);
  s.paper_layers = PaperLayers();
  s.lss_layers = LssLayers();
  return s;
}

void BM_LabelSample(benchmark::State& state, Semantics semantics) {
  const Scene s = MakeScene();
  LabelContext context;
  context.semantics = semantics;
  context.layers = &s.paper_layers;
  context.map = s.index.get();
  LabelStats stats;
  for (auto _ : state) {
    std::vector<LabelBits> labels = LabelSample(s.sample, GridSpec{}, context, &stats);
    benchmark::DoNotOptimize(labels.data());
  }
  state.counters["labels/s"] =
      benchmark::Counter(static_cast<double>(state.iterations() * s.sample.cameras.size()),
                         benchmark::Counter::kIsRate);
  // Map polygons met by the 6 windows of one sample.
  int met = 0;
  for (const scene::Camera& camera : s.sample.cameras) {
    const geom::Affine2 world_from_bev = geom::WorldFromBevAffine(camera.world_from_camera);
    const GridSpec g;
    const geom::Quad window = {
        world_from_bev({g.x_max_m(), g.z_min_m}), world_from_bev({g.x_max_m(), g.z_max_m()}),
        world_from_bev({g.x_min_m, g.z_max_m()}), world_from_bev({g.x_min_m, g.z_min_m})};
    for (int g = 0; g < 2; ++g) met += static_cast<int>(s.index->polygons().Query(g, window).ids.size());
  }
  state.counters["polygons/sample"] = met;
}
BENCHMARK_CAPTURE(BM_LabelSample, default, Semantics::kDefault)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LabelSample, roddick, Semantics::kRoddick)->Unit(benchmark::kMillisecond);

// One ego-centred label per sample (the `lss` preset: 200 x 200 at 0.5 m over
// [-50, 50)^2, 6 layers), LiDAR traced to the grid's corners.
void BM_LabelEgo(benchmark::State& state) {
  const Scene s = MakeScene();
  LabelContext context;
  context.layers = &s.lss_layers;
  context.map = s.index.get();
  scene::Sample sample = s.sample;
  sample.world_from_ego = sample.sweep.world_from_points;
  sample.world_from_ego.translation().z() = 0;
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, geom::GroundGrid{})};
  LabelStats stats;
  for (auto _ : state) {
    const SampleLabeler labeler(sample, context, views, &stats);
    LabelBits label = labeler.Label<std::uint16_t>(0, -1);
    benchmark::DoNotOptimize(label.data());
  }
  state.counters["labels/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LabelEgo)->Unit(benchmark::kMillisecond);

// A street grid for the line and outline layers: blocks of 80 m, streets 12 m
// wide (a road_segment per street stretch and per intersection, two lanes of
// 6 m along each stretch), four 3 m ped crossings per intersection, and a
// lane divider (20 vertices) plus a road divider along every stretch, over
// 480 m x 480 m around the ego.
struct StreetMap {
  std::vector<scene::MapPolygon> polygons;
  std::vector<scene::MapLine> lines;
};

StreetMap MakeStreets(const Eigen::Vector2d& ego) {
  StreetMap m;
  const auto rect = [&](const char* layer, double x0, double y0, double x1, double y1) {
    scene::MapPolygon p;
    p.layer = layer;
    p.token = layer + std::to_string(m.polygons.size());
    p.world.exterior = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
    m.polygons.push_back(std::move(p));
  };
  const auto line = [&](const char* layer, Eigen::Vector2d a, Eigen::Vector2d b) {
    scene::MapLine l{layer, {}, layer + std::to_string(m.lines.size())};
    for (int k = 0; k < 20; ++k) l.world.push_back(a + (b - a) * (k / 19.0));
    m.lines.push_back(std::move(l));
  };
  constexpr double kBlock = 80, kHalf = 6;
  for (int i = -3; i <= 3; ++i)
    for (int j = -3; j <= 3; ++j) {
      const double cx = ego.x() + i * kBlock + 7, cy = ego.y() + j * kBlock - 11;
      rect("road_segment", cx - kHalf, cy - kHalf, cx + kHalf, cy + kHalf);  // the intersection
      for (const auto& [x0, y0, x1, y1] : {std::array{cx - kHalf - 3, cy - kHalf, cx - kHalf, cy + kHalf},
                                            std::array{cx + kHalf, cy - kHalf, cx + kHalf + 3, cy + kHalf},
                                            std::array{cx - kHalf, cy - kHalf - 3, cx + kHalf, cy - kHalf},
                                            std::array{cx - kHalf, cy + kHalf, cx + kHalf, cy + kHalf + 3}})
        rect("ped_crossing", x0, y0, x1, y1);
      // The stretch east and the stretch north of the intersection.
      const double ex0 = cx + kHalf, ex1 = cx + kBlock - kHalf, ny0 = cy + kHalf, ny1 = cy + kBlock - kHalf;
      rect("road_segment", ex0, cy - kHalf, ex1, cy + kHalf);
      rect("lane", ex0, cy - kHalf, ex1, cy);
      rect("lane", ex0, cy, ex1, cy + kHalf);
      rect("road_segment", cx - kHalf, ny0, cx + kHalf, ny1);
      rect("lane", cx - kHalf, ny0, cx, ny1);
      rect("lane", cx, ny0, cx + kHalf, ny1);
      line("road_divider", {ex0, cy}, {ex1, cy});
      line("lane_divider", {ex0, cy + 3}, {ex1, cy + 3});
      line("road_divider", {cx, ny0}, {cx, ny1});
      line("lane_divider", {cx - 3, ny0}, {cx - 3, ny1});
    }
  return m;
}

LayerSet HdMapNetLayers() {
  LayerSet set;
  set.layers = {{"divider", {.map_lines = {"road_divider", "lane_divider"}, .line_width_m = 0.75}},
                {"ped_crossing", {.map_polygon_boundaries = {"ped_crossing"}, .line_width_m = 0.75}},
                {"boundary", {.map_polygon_boundaries = {"road_segment", "lane"}, .line_width_m = 0.75}}};
  return set;
}

// The map part of an hdmapnet label (400 x 200 at 0.15 m; the trace, shared
// with nothing, is built once outside the loop): dividers, crossing and road
// outlines (GEOS clip + union per label).
void BM_LabelHdMapNetMap(benchmark::State& state) {
  const Scene s = MakeScene();
  const StreetMap streets = MakeStreets(Eigen::Vector2d(500, 300));
  const MapIndex index(streets.polygons, streets.lines);
  const LayerSet layers = HdMapNetLayers();
  LabelContext context;
  context.layers = &layers;
  context.map = &index;
  scene::Sample sample = s.sample;
  sample.world_from_ego = sample.sweep.world_from_points;
  sample.world_from_ego.translation().z() = 0;
  const geom::View views[] = {
      GroundViewOf(sample, geom::ViewFrame::kEgo, geom::GroundGrid{-30, 30, -15, 15, 0.15})};
  LabelStats stats;
  const SampleLabeler labeler(sample, context, views, &stats);
  for (auto _ : state) {
    LabelBits label = labeler.Label<std::uint16_t>(0, -1);
    benchmark::DoNotOptimize(label.data());
  }
  state.counters["labels/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LabelHdMapNetMap)->Unit(benchmark::kMillisecond);

// `--vectors` of the same view: clip, union and outline, with and without
// resampling to 20 points.
void BM_MapVectors(benchmark::State& state) {
  const StreetMap streets = MakeStreets(Eigen::Vector2d(500, 300));
  const MapIndex index(streets.polygons, streets.lines);
  const LayerSet layers = HdMapNetLayers();
  scene::Sample sample;
  sample.world_from_ego.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  sample.world_from_ego.translation() = Eigen::Vector3d(500, 300, 0);
  const geom::View view = GroundViewOf(sample, geom::ViewFrame::kEgo, geom::GroundGrid{-30, 30, -15, 15, 0.15});
  const VectorOptions options{.points_per_element = static_cast<int>(state.range(0))};
  std::size_t elements = 0;
  for (auto _ : state) {
    const std::vector<MapElement> vectors = MapVectorsInView(index, layers, view, options);
    elements = vectors.size();
    benchmark::DoNotOptimize(vectors.data());
  }
  state.counters["elements"] = static_cast<double>(elements);
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MapVectors)->Arg(0)->Arg(20)->Unit(benchmark::kMicrosecond);

// Map lines meeting a view's window: 4 000 random-walk dividers (8 vertices
// of up to 15 m) over 2 km x 2 km, the scale of a nuScenes location, and a
// 100 m x 100 m window at random yaw. Arg 0: MapIndex::LinesNear (the STRtree
// of the line envelopes); 1: the box test per line it replaced, for
// comparison.
void BM_MapLinesNear(benchmark::State& state) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coord(0, 2000), step(-15, 15),
      angle(0, 2 * std::numbers::pi);
  std::vector<scene::MapLine> lines;
  std::vector<std::array<double, 4>> boxes;  // x0, y0, x1, y1 (the plain scan's)
  for (int i = 0; i < 4000; ++i) {
    scene::MapLine line{i % 2 == 0 ? "lane_divider" : "road_divider", {}, std::to_string(i)};
    double x = coord(rng), y = coord(rng);
    std::array<double, 4> box{x, y, x, y};
    for (int k = 0; k < 8; ++k, x += step(rng), y += step(rng)) {
      line.world.emplace_back(x, y);
      box = {std::min(box[0], x), std::min(box[1], y), std::max(box[2], x), std::max(box[3], y)};
    }
    if (line.layer == "lane_divider") boxes.push_back(box);
    lines.push_back(std::move(line));
  }
  const MapIndex index({}, lines);
  std::vector<geom::Quad> windows;
  for (int q = 0; q < 256; ++q) {
    const geom::Point2 c(coord(rng), coord(rng));
    const double a = angle(rng);
    const Eigen::Vector2d u(std::cos(a), std::sin(a)), v(-std::sin(a), std::cos(a));
    windows.push_back(
        {c - 50 * u - 50 * v, c + 50 * u - 50 * v, c + 50 * u + 50 * v, c - 50 * u + 50 * v});
  }
  std::size_t q = 0, hits = 0, queries = 0;
  for (auto _ : state) {
    const geom::Quad& w = windows[q++ % windows.size()];
    if (state.range(0) == 0) {
      const std::vector<const scene::MapLine*> near = index.LinesNear("lane_divider", w);
      hits += near.size();
      benchmark::DoNotOptimize(near.data());
    } else {
      double x0 = w[0].x(), x1 = x0, y0 = w[0].y(), y1 = y0;
      for (const geom::Point2& p : w) {
        x0 = std::min(x0, p.x()), x1 = std::max(x1, p.x());
        y0 = std::min(y0, p.y()), y1 = std::max(y1, p.y());
      }
      std::vector<int> near;
      for (int i = 0; i < static_cast<int>(boxes.size()); ++i)
        if (boxes[i][2] >= x0 && boxes[i][0] <= x1 && boxes[i][3] >= y0 && boxes[i][1] <= y1)
          near.push_back(i);
      hits += near.size();
      benchmark::DoNotOptimize(near.data());
    }
    ++queries;
  }
  state.counters["lines/query"] =
      static_cast<double>(hits) / static_cast<double>(std::max<std::size_t>(1, queries));
  state.counters["queries/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MapLinesNear)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace bev::labels

BENCHMARK_MAIN();
