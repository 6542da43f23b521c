#include "labels/label_camera.h"

#include <algorithm>
#include <optional>

#include "core/check.h"
#include "geom/bev_frame.h"
#include "raster/fill_polygon.h"
#include "visibility/field_of_view.h"
#include "visibility/roddick_occlusion.h"

namespace bev::labels {
namespace {

// Work done once per sample and shared by its cameras.
struct SampleWork {
  std::optional<visibility::ObservationGrid> observed;  // kDefault only
};

SampleWork PrepareSample(const scene::Sample& sample, const LabelContext& context,
                         LabelStats* stats) {
  SampleWork work;
  if (context.semantics != Semantics::kDefault) return work;
  std::vector<visibility::SweepView> sweeps;
  sweeps.push_back(
      {sample.sweep.points, sample.sweep.world_from_points, sample.sweep.origin_in_points});
  const int num_previous =
      std::min<int>(context.num_previous_sweeps, static_cast<int>(sample.previous_sweeps.size()));
  for (int i = 0; i < num_previous; ++i) {
    const scene::Sweep& s = sample.previous_sweeps[i];
    sweeps.push_back({s.points, s.world_from_points, s.origin_in_points});
  }
  // The keyframe's annotated obstacles hide what they hide whatever the
  // sweeps saw (the shadow rule; the ground trace ignores them).
  visibility::TraceOptions trace = context.trace;
  std::vector<visibility::ObstacleBox> obstacles;
  if (trace.rule == visibility::VisibilityRule::kShadow) {
    obstacles.reserve(sample.boxes.size());
    for (const scene::Box& box : sample.boxes) {
      const std::array<geom::Point2, 4> foot = geom::BoxFootprint(
          box.center_world, box.world_from_box_rotation, box.length_m, box.width_m, box.height_m);
      obstacles.push_back({foot,
                           box.center_world.z() - 0.5 * box.height_m,
                           box.center_world.z() + 0.5 * box.height_m});
    }
    trace.keyframe_boxes = obstacles;
  }
  visibility::TraceStats trace_stats;
  work.observed = visibility::TraceObservations(sweeps, trace, &trace_stats);
  stats->points_traced += trace_stats.num_traced;
  return work;
}

geom::Polygon2 MapPolygon(const geom::Polygon2& world, const geom::Affine2& bev_from_world) {
  geom::Polygon2 bev;
  bev.exterior.reserve(world.exterior.size());
  for (const geom::Point2& p : world.exterior) bev.exterior.push_back(bev_from_world(p));
  bev.holes.resize(world.holes.size());
  for (std::size_t h = 0; h < world.holes.size(); ++h) {
    bev.holes[h].reserve(world.holes[h].size());
    for (const geom::Point2& p : world.holes[h]) bev.holes[h].push_back(bev_from_world(p));
  }
  return bev;
}

// The box's footprint in BEV metres (x, z) by the chosen corner rule.
geom::Ring BoxRing(const scene::Box& box, const scene::Camera& camera,
                   const geom::Affine2& bev_from_world, BoxCornerRule rule) {
  geom::Ring ring;
  ring.reserve(4);
  if (rule == BoxCornerRule::kBottomThroughBevAffine) {
    for (const geom::Point2& p : geom::BoxFootprint(box.center_world, box.world_from_box_rotation,
                                                    box.length_m, box.width_m, box.height_m))
      ring.push_back(bev_from_world(p));
  } else {
    const geom::Rigid3 camera_from_world = camera.world_from_camera.inverse();
    for (const Eigen::Vector3d& p :
         geom::BoxFaceCorners(box.center_world, box.world_from_box_rotation, box.length_m,
                              box.width_m, box.height_m, geom::BoxFace::kTop)) {
      const Eigen::Vector3d c = camera_from_world * p;
      ring.emplace_back(c.x(), c.z());
    }
  }
  return ring;
}

// The camera's BEV rectangle in world (x, y), vertices in Shapely box() order
// (the reference builds it with box(*extents) and maps it by the affine).
geom::Quad WorldWindow(const GridSpec& spec, const geom::Affine2& world_from_bev) {
  const double x1 = spec.x_min_m, z1 = spec.z_min_m, x2 = spec.x_max_m(), z2 = spec.z_max_m();
  return {world_from_bev(geom::Point2(x2, z1)), world_from_bev(geom::Point2(x2, z2)),
          world_from_bev(geom::Point2(x1, z2)), world_from_bev(geom::Point2(x1, z1))};
}

raster::RasterView RasterViewOf(const scene::RasterMap& map) {
  return {map.rows, map.cols, map.values, map.pixel_from_world};
}

Eigen::Matrix3d Homogeneous(const geom::Affine2& affine) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  m.topLeftCorner<2, 2>() = affine.linear;
  m.topRightCorner<2, 1>() = affine.translation;
  return m;
}

// The layer a box goes to, or -1 when it is not drawn.
int BoxLayer(const scene::Box& box, const LabelContext& context, LabelStats* stats) {
  if (context.min_lidar_points > 0 && box.num_lidar_points >= 0 &&
      box.num_lidar_points < context.min_lidar_points) {
    ++stats->boxes_dropped_few_points;
    return -1;
  }
  const int num_classes = context.classes.num_classes();
  if (box.class_index < 0 || box.class_index >= num_classes) {
    ++stats->boxes_unmapped;
    return context.unmapped == UnmappedPolicy::kInvalid ? context.classes.invalid_bit() : -1;
  }
  ++stats->boxes_drawn;
  return box.class_index;
}

LabelBits LabelDefault(const scene::Sample& sample, const scene::Camera& camera,
                       const LabelContext& context, const SampleWork& work, LabelStats* stats) {
  const GridSpec& spec = context.grid;
  const geom::Affine2 world_from_bev = geom::WorldFromBevAffine(camera.world_from_camera);
  const geom::Affine2 bev_from_world = world_from_bev.Inverse();
  const int num_classes = context.classes.num_classes();
  LabelBits label(spec, 0);

  if (context.map_index != nullptr) {
    const geom::Quad window = WorldWindow(spec, world_from_bev);
    for (int c = 0; c < num_classes; ++c) {
      const geom::PolygonQuery query = context.map_index->Query(c, window);
      stats->polygons_skipped_invalid += query.num_invalid;
      // No clipping needed: the exact fill ignores everything off the grid.
      for (int id : query.ids)
        raster::OrPolygon(MapPolygon(context.map_index->polygon(id), bev_from_world),
                          static_cast<std::uint16_t>(1u << c), &label);
    }
  }
  if (sample.raster_map != nullptr) {
    const scene::RasterMap& map = *sample.raster_map;
    const Mask drivable =
        raster::ResampleRaster(RasterViewOf(map), Homogeneous(world_from_bev), spec,
                               {context.raster_sampling, raster::CellPoint::kCenter, 0.5});
    const auto bit = static_cast<std::uint16_t>(1u << map.class_index);
    for (std::size_t i = 0; i < label.size(); ++i)
      if (drivable.data()[i]) label.data()[i] |= bit;
  }

  for (const scene::Box& box : sample.boxes) {
    const int layer = BoxLayer(box, context, stats);
    if (layer < 0) continue;
    geom::Polygon2 footprint;
    footprint.exterior = BoxRing(box, camera, bev_from_world, context.box_corners);
    raster::OrPolygon(footprint, static_cast<std::uint16_t>(1u << layer), &label);
  }

  const Mask fov =
      visibility::FieldOfViewMask(spec, camera.intrinsics(0, 0), camera.intrinsics(0, 2),
                                  camera.width_px, visibility::CellPoint::kCenter);
  const Mask observed = visibility::ObservedMask(*work.observed, spec, world_from_bev,
                                                 visibility::CellPoint::kCenter);
  const auto invalid = static_cast<std::uint16_t>(1u << context.classes.invalid_bit());
  for (std::size_t i = 0; i < label.size(); ++i)
    if (!(fov.data()[i] & observed.data()[i])) label.data()[i] |= invalid;
  return label;
}

LabelBits LabelRoddick(const scene::Sample& sample, const scene::Camera& camera,
                       const LabelContext& context, LabelStats* stats) {
  const GridSpec& spec = context.grid;
  const geom::Affine2 world_from_bev = geom::WorldFromBevAffine(camera.world_from_camera);
  const geom::Affine2 bev_from_world = world_from_bev.Inverse();
  const int num_classes = context.classes.num_classes();
  // One uint8 layer per class plus INVALID, as the reference renders them: a
  // hole clears cells of its own layer only.
  std::vector<Mask> layers(static_cast<std::size_t>(num_classes) + 1, Mask(spec, 0));

  if (context.map_index != nullptr) {
    const geom::Quad window = WorldWindow(spec, world_from_bev);
    for (int c = 0; c < num_classes; ++c) {
      const geom::PolygonQuery query = context.map_index->Query(c, window);
      stats->polygons_skipped_invalid += query.num_invalid;
      for (int id : query.ids)
        for (const geom::Polygon2& part : context.map_index->ClipToQuad(id, window))
          raster::FillPolygonRoddick(MapPolygon(part, bev_from_world), &layers[c]);
    }
  }
  if (sample.raster_map != nullptr) {
    const scene::RasterMap& map = *sample.raster_map;
    std::optional<PreparedRasters> local;
    PreparedRasters* prepared = context.prepared_rasters;
    if (prepared == nullptr) prepared = &local.emplace();
    const Mask drivable = raster::ResampleSpline(prepared->Spline(map), Homogeneous(world_from_bev),
                                                 spec, raster::CellPoint::kCorner);
    Mask& layer = layers[map.class_index];
    for (std::size_t i = 0; i < layer.size(); ++i) layer.data()[i] |= drivable.data()[i];
  }

  for (const scene::Box& box : sample.boxes) {
    const int layer = BoxLayer(box, context, stats);
    if (layer < 0) continue;
    raster::FillConvexPolyRoddick(BoxRing(box, camera, bev_from_world, context.box_corners), 1,
                                  &layers[layer]);
  }

  const Mask fov =
      visibility::FieldOfViewMask(spec, camera.intrinsics(0, 0), camera.intrinsics(0, 2),
                                  camera.width_px, visibility::CellPoint::kCorner);
  const Mask occluded = visibility::RoddickOcclusionMask(
      spec, sample.sweep.points,
      camera.world_from_camera.inverse() * sample.sweep.world_from_points);

  // Layer by layer, each a sequential pass the compiler vectorises (cell by
  // cell across 15 layers was a strided walk, slower than the fills).
  LabelBits label(spec, 0);
  std::uint16_t* bits = label.data();
  const std::size_t cells = label.size();
  for (int c = 0; c < num_classes; ++c) {
    const std::uint8_t* layer = layers[c].data();
    for (std::size_t i = 0; i < cells; ++i)
      bits[i] |= static_cast<std::uint16_t>((layer[i] != 0) << c);
  }
  const std::uint8_t* unmapped = layers[num_classes].data();
  const std::uint8_t* in_view = fov.data();
  const std::uint8_t* hidden = occluded.data();
  for (std::size_t i = 0; i < cells; ++i)
    bits[i] |= static_cast<std::uint16_t>((unmapped[i] || !in_view[i] || hidden[i]) << num_classes);
  return label;
}

LabelBits LabelWithWork(const scene::Sample& sample, int camera_index, const LabelContext& context,
                        const SampleWork& work, LabelStats* stats) {
  BEV_CHECK(camera_index >= 0 && camera_index < static_cast<int>(sample.cameras.size()));
  // 16-bit labels: the classes and INVALID must fit.
  BEV_CHECK(context.classes.invalid_bit() < 16);
  const scene::Camera& camera = sample.cameras[camera_index];
  return context.semantics == Semantics::kDefault
             ? LabelDefault(sample, camera, context, work, stats)
             : LabelRoddick(sample, camera, context, stats);
}

}  // namespace

const raster::PreparedSplineRaster& PreparedRasters::Spline(const scene::RasterMap& map) {
  std::lock_guard lock(mutex_);
  std::unique_ptr<raster::PreparedSplineRaster>& spline = splines_[&map];
  if (!spline) spline = std::make_unique<raster::PreparedSplineRaster>(RasterViewOf(map));
  return *spline;
}

LabelStats& LabelStats::operator+=(const LabelStats& o) {
  polygons_skipped_invalid += o.polygons_skipped_invalid;
  boxes_drawn += o.boxes_drawn;
  boxes_unmapped += o.boxes_unmapped;
  boxes_dropped_few_points += o.boxes_dropped_few_points;
  points_traced += o.points_traced;
  return *this;
}

LabelBits LabelCamera(const scene::Sample& sample, int camera_index, const LabelContext& context,
                      LabelStats* stats) {
  LabelStats local;
  const SampleWork work = PrepareSample(sample, context, &local);
  LabelBits label = LabelWithWork(sample, camera_index, context, work, &local);
  if (stats != nullptr) *stats += local;
  return label;
}

std::vector<LabelBits> LabelSample(const scene::Sample& sample, const LabelContext& context,
                                   LabelStats* stats) {
  LabelStats local;
  const SampleWork work = PrepareSample(sample, context, &local);
  std::vector<LabelBits> labels;
  labels.reserve(sample.cameras.size());
  for (int i = 0; i < static_cast<int>(sample.cameras.size()); ++i)
    labels.push_back(LabelWithWork(sample, i, context, work, &local));
  if (stats != nullptr) *stats += local;
  return labels;
}

std::unique_ptr<geom::PolygonIndex> BuildMapIndex(const std::vector<scene::MapPolygon>& polygons) {
  std::vector<geom::IndexedPolygon> indexed;
  indexed.reserve(polygons.size());
  for (const scene::MapPolygon& p : polygons) indexed.push_back({p.world, p.class_index, p.valid});
  return std::make_unique<geom::PolygonIndex>(indexed);
}

}  // namespace bev::labels
