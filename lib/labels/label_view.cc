#include "labels/label_view.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

#include "core/check.h"
#include "geom/bev_frame.h"
#include "labels/map_vectors.h"
#include "raster/devkit_draw.h"
#include "raster/fill_line.h"
#include "raster/fill_polygon.h"
#include "visibility/field_of_view.h"
#include "visibility/roddick_occlusion.h"

namespace bev::labels {
namespace {

geom::Polygon2 MapPolygon(const geom::Polygon2& world, const geom::Affine2& plane_from_world) {
  geom::Polygon2 plane;
  plane.exterior.reserve(world.exterior.size());
  for (const geom::Point2& p : world.exterior) plane.exterior.push_back(plane_from_world(p));
  plane.holes.resize(world.holes.size());
  for (std::size_t h = 0; h < world.holes.size(); ++h) {
    plane.holes[h].reserve(world.holes[h].size());
    for (const geom::Point2& p : world.holes[h]) plane.holes[h].push_back(plane_from_world(p));
  }
  return plane;
}

// The box's footprint in the view's plane by the chosen corner rule.
geom::Ring BoxRing(const scene::Box& box, const scene::Camera* camera,
                   const geom::Affine2& plane_from_world, BoxCornerRule rule) {
  geom::Ring ring;
  ring.reserve(4);
  if (rule == BoxCornerRule::kBottomThroughBevAffine || camera == nullptr) {
    for (const geom::Point2& p : geom::BoxFootprint(box.center_world, box.world_from_box_rotation,
                                                    box.length_m, box.width_m, box.height_m))
      ring.push_back(plane_from_world(p));
  } else {
    const geom::Rigid3 camera_from_world = camera->world_from_camera.inverse();
    for (const Eigen::Vector3d& p :
         geom::BoxFaceCorners(box.center_world, box.world_from_box_rotation, box.length_m,
                              box.width_m, box.height_m, geom::BoxFace::kTop)) {
      const Eigen::Vector3d c = camera_from_world * p;
      ring.emplace_back(c.x(), c.z());
    }
  }
  return ring;
}

// The view's rectangle in world (x, y), vertices in Shapely box() order (the
// reference builds it with box(*extents) and maps it by the affine).
geom::Quad WorldWindow(const GridSpec& spec, const geom::Affine2& world_from_plane) {
  const double x1 = spec.x_min_m, z1 = spec.z_min_m, x2 = spec.x_max_m(), z2 = spec.z_max_m();
  return {world_from_plane(geom::Point2(x2, z1)), world_from_plane(geom::Point2(x2, z2)),
          world_from_plane(geom::Point2(x1, z2)), world_from_plane(geom::Point2(x1, z1))};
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

// AND of two masks in place. Pointers in locals and restrict: uint8 stores
// may alias anything, so through the Grid members every iteration would
// reload them and the loop would not vectorise.
void AndInto(const Mask& mask, Mask* into) {
  std::uint8_t* __restrict out = into->data();
  const std::uint8_t* __restrict in = mask.data();
  const std::size_t n = into->size();
  for (std::size_t i = 0; i < n; ++i) out[i] &= in[i];
}

// A camera's field of view on a grid: FieldOfViewMask and FieldOfViewSpans.
struct FieldOfView {
  Mask mask;
  std::vector<visibility::ColumnSpan> spans;
};

// The field of view of a camera, which is the same for every sample it takes
// (its intrinsics and the grid stay): the last few are kept per thread, a
// rig's cameras being a handful. The reference stays valid until the
// thread's next call.
const FieldOfView& CameraFieldOfView(const GridSpec& spec, const scene::Camera& camera,
                                     visibility::CellPoint point) {
  const double fu_px = camera.intrinsics(0, 0), cu_px = camera.intrinsics(0, 2);
  const int width_px = camera.width_px;
  struct Entry {
    GridSpec spec;
    double fu_px, cu_px;
    int width_px;
    visibility::CellPoint point;
    FieldOfView view;
  };
  thread_local std::vector<Entry> kept;
  for (const Entry& e : kept)
    if (e.spec == spec && e.fu_px == fu_px && e.cu_px == cu_px && e.width_px == width_px && e.point == point)
      return e.view;
  if (kept.size() == 8) kept.erase(kept.begin());
  kept.push_back({spec, fu_px, cu_px, width_px, point,
                  {visibility::FieldOfViewMask(spec, fu_px, cu_px, width_px, point),
                   visibility::FieldOfViewSpans(spec, fu_px, cu_px, width_px, point)}});
  return kept.back().view;
}

// Where the label of one view is drawn, by the rule of the semantics.
// kDefault: exact fills at cell centres straight into the bits. kRoddick: one
// uint8 mask per layer plus INVALID, as the reference renders them (a hole
// clears cells of its own layer only), combined at the end.
template <typename Bits>
class Canvas {
 public:
  Canvas(const GridSpec& spec, Semantics semantics, int num_layers)
      : semantics_(semantics), num_layers_(num_layers), bits_(spec, 0) {
    if (semantics_ == Semantics::kRoddick)
      masks_.assign(static_cast<std::size_t>(num_layers) + 1, Mask(spec, 0));
  }
  const GridSpec& spec() const { return bits_.spec(); }

  void MapPolygon(const geom::Polygon2& plane_polygon, std::uint64_t layers) {
    if (semantics_ == Semantics::kDefault) {
      OrPolygon(plane_polygon, static_cast<Bits>(layers));
    } else {
      ForEachBit(layers, [&](int k) { raster::FillPolygonRoddick(plane_polygon, &masks_[k]); });
    }
  }

  // The default line rule only: the reference protocols of camera labels
  // have no lines (CheckRunOptions refuses the combination).
  void Line(const raster::Polyline& plane_line, double width_m, std::uint64_t layers) {
    BEV_CHECK(semantics_ == Semantics::kDefault);
    raster::OrPolyline<Bits>(plane_line, width_m, static_cast<Bits>(layers), &bits_);
  }

  // The reference's box fill; the default one is OrSpans of the footprint's
  // spans, which the caller keeps for the visibility too.
  void RoddickBox(const geom::Ring& ring, std::uint64_t layers) {
    BEV_CHECK(semantics_ != Semantics::kDefault);
    ForEachBit(layers, [&](int k) { raster::FillConvexPolyRoddick(ring, 1, &masks_[k]); });
  }

  void OrSpans(std::span<const raster::Span> spans, std::uint64_t layers) {
    BEV_CHECK(semantics_ == Semantics::kDefault);
    const Bits value = static_cast<Bits>(layers);
    for (const raster::Span& s : spans) {
      Bits* row = bits_.row_data(s.row);
      for (int col = s.col_begin; col < s.col_end; ++col) row[col] |= value;
    }
  }

  // ORs devkit canvas bits (rows = the view's y, columns = its x: the
  // transpose of the label's [i, j]) into the label.
  void OrTransposed(const Grid<Bits>& canvas) {
    BEV_CHECK(canvas.spec().rows == bits_.spec().cols && canvas.spec().cols == bits_.spec().rows);
    for (int i = 0; i < bits_.spec().rows; ++i) {
      Bits* row = bits_.row_data(i);
      const Bits* column = canvas.data() + i;
      const std::size_t stride = static_cast<std::size_t>(canvas.spec().cols);
      for (int j = 0; j < bits_.spec().cols; ++j) row[j] |= column[j * stride];
    }
  }

  // ORs a 0/1 mask into `layers`.
  void OrMask(const Mask& mask, std::uint64_t layers) {
    if (semantics_ == Semantics::kDefault) {
      const Bits value = static_cast<Bits>(layers);
      Bits* out = bits_.data();
      const std::uint8_t* in = mask.data();
      // Without a branch, so that it vectorises: raster masks are ragged.
      for (std::size_t i = 0; i < bits_.size(); ++i) out[i] |= in[i] != 0 ? value : Bits{0};
    } else {
      ForEachBit(layers, [&](int k) {
        std::uint8_t* layer = masks_[k].data();
        for (std::size_t i = 0; i < masks_[k].size(); ++i) layer[i] |= mask.data()[i];
      });
    }
  }

  // The label: `valid` holds 1 where the cell is observable (field of view and
  // visibility combined by the caller).
  Grid<Bits> Finish(const Mask& valid) && {
    const Bits invalid = static_cast<Bits>(Bits{1} << num_layers_);
    Bits* bits = bits_.data();
    const std::size_t cells = bits_.size();
    if (semantics_ == Semantics::kRoddick) {
      // Layer by layer, each a sequential pass the compiler vectorises (cell
      // by cell across 15 layers was a strided walk, slower than the fills).
      for (int c = 0; c < num_layers_; ++c) {
        const std::uint8_t* layer = masks_[c].data();
        for (std::size_t i = 0; i < cells; ++i) bits[i] |= static_cast<Bits>(Bits{layer[i] != 0} << c);
      }
      const std::uint8_t* unmapped = masks_[num_layers_].data();
      for (std::size_t i = 0; i < cells; ++i) bits[i] |= unmapped[i] ? invalid : Bits{0};
    }
    const std::uint8_t* __restrict ok = valid.data();
    for (std::size_t i = 0; i < cells; ++i) bits[i] |= ok[i] ? Bits{0} : invalid;
    return std::move(bits_);
  }

 private:
  template <typename F>
  static void ForEachBit(std::uint64_t layers, F f) {
    for (int k = 0; layers != 0; ++k, layers >>= 1)
      if (layers & 1) f(k);
  }
  void OrPolygon(const geom::Polygon2& polygon, Bits value) {
    thread_local std::vector<raster::Span> spans;
    spans.clear();
    raster::PolygonSpans(polygon, bits_.spec(), &spans);
    OrSpans(spans, value);
  }

  Semantics semantics_;
  int num_layers_;
  Grid<Bits> bits_;
  std::vector<Mask> masks_;  // kRoddick
};

// Max-norm distance from `origin` to the farthest corner of any view: the
// half extent an axis-aligned trace grid centred there needs to cover them.
double HalfExtentCovering(std::span<const geom::View> views, const Eigen::Vector2d& origin) {
  double extent = 0;
  for (const geom::View& view : views)
    for (const geom::Point2& corner : geom::WorldCorners(view))
      extent = std::max({extent, std::abs(corner.x() - origin.x()), std::abs(corner.y() - origin.y())});
  return extent;
}

// kBevfusion's map sources: each map layer drawn into its own canvas mask by
// the devkit's rules (a hole clears only its own map layer), ORed into the
// layers that take it.
template <typename Bits>
void DrawDevkitMapLayers(const MapIndex& map, const LayerSet& layers, const geom::DevkitPatch& patch,
                         Canvas<Bits>* canvas, LabelStats* stats) {
  GridSpec canvas_spec;
  canvas_spec.rows = canvas->spec().cols;
  canvas_spec.cols = canvas->spec().rows;
  // Layers are ORed in canvas order (sequential), transposed once at the end.
  Grid<Bits> canvas_bits(canvas_spec, 0);
  Mask mask(canvas_spec, 0);
  const auto or_mask = [&](int k) {
    const Bits bit = static_cast<Bits>(Bits{1} << k);
    Bits* out = canvas_bits.data();
    const std::uint8_t* in = mask.data();
    for (std::size_t i = 0; i < mask.size(); ++i) out[i] |= in[i] ? bit : Bits{0};
  };
  for (int k = 0; k < layers.num_layers(); ++k) {
    const LayerSources& sources = layers.layers[k].sources;
    for (const std::string& source : sources.map_polygons) {
      const geom::DevkitMapLayer* layer = map.DevkitLayer(source);
      if (layer == nullptr) continue;
      bool drawn = false;
      std::fill(mask.data(), mask.data() + mask.size(), std::uint8_t{0});
      stats->map_geometries_unclipped +=
          layer->ForEachPolygon(patch, [&](const geom::DevkitMapLayer::CanvasPolygons& polygons) {
            raster::FillPolygonsDevkit(polygons.exteriors, polygons.holes, &mask);
            drawn = true;
          });
      if (drawn) or_mask(k);
    }
    for (const std::string& source : sources.map_lines) {
      const geom::DevkitMapLayer* layer = map.DevkitLayer(source);
      if (layer == nullptr) continue;
      bool drawn = false;
      std::fill(mask.data(), mask.data() + mask.size(), std::uint8_t{0});
      stats->map_geometries_unclipped += layer->ForEachLinePart(patch, [&](const std::vector<geom::Point2>& part) {
        raster::DrawPolylineDevkit(part, &mask);
        drawn = true;
      });
      if (drawn) or_mask(k);
    }
  }
  canvas->OrTransposed(canvas_bits);
}

}  // namespace

MapIndex::MapIndex(const std::vector<scene::MapPolygon>& polygons, std::vector<scene::MapLine> lines,
                   bool devkit_layers) {
  if (devkit_layers) {
    // Map order within each layer, as the devkit walks the records.
    std::map<std::string, std::vector<geom::Polygon2>> polygon_layers;
    for (const scene::MapPolygon& p : polygons) polygon_layers[p.layer].push_back(p.world);
    for (auto& [name, layer] : polygon_layers)
      // The devkit takes every drivable_area polygon, and only GEOS-valid ones of other layers.
      devkit_layers_.emplace(name, geom::DevkitMapLayer::Polygons(layer, name == "drivable_area"));
    std::map<std::string, std::vector<std::vector<geom::Point2>>> line_layers;
    for (const scene::MapLine& l : lines) line_layers[l.layer].push_back(l.world);
    for (auto& [name, layer] : line_layers) devkit_layers_.emplace(name, geom::DevkitMapLayer::Lines(layer));
  }
  for (scene::MapLine& line : lines) {
    const auto& pts = line.world;
    if (pts.empty()) continue;
    geom::Envelope box{pts[0].x(), pts[0].y(), pts[0].x(), pts[0].y()};
    for (const geom::Point2& p : pts) {
      box.x_min = std::min(box.x_min, p.x());
      box.x_max = std::max(box.x_max, p.x());
      box.y_min = std::min(box.y_min, p.y());
      box.y_max = std::max(box.y_max, p.y());
    }
    LineLayer& layer = lines_[line.layer];
    layer.envelopes.push_back(box);
    layer.lines.push_back(std::move(line));
  }
  for (auto& [name, layer] : lines_) {
    layer.index = std::make_unique<geom::EnvelopeIndex>(layer.envelopes);
    layer.envelopes = {};
  }
  std::vector<geom::IndexedPolygon> indexed;
  indexed.reserve(polygons.size());
  for (const scene::MapPolygon& p : polygons) {
    int group = LayerGroup(p.layer);
    if (group < 0) {
      group = static_cast<int>(layer_names_.size());
      layer_names_.push_back(p.layer);
    }
    indexed.push_back({p.world, group, p.valid});
    polygon_tokens_.push_back(p.token);
    polygon_fields_.push_back(p.fields);
  }
  index_ = std::make_unique<geom::PolygonIndex>(indexed);
}

std::vector<const scene::MapLine*> MapIndex::LinesNear(std::string_view name,
                                                       const geom::Quad& window) const {
  std::vector<const scene::MapLine*> out;
  const auto it = lines_.find(name);
  if (it == lines_.end()) return out;
  double x0 = window[0].x(), x1 = x0, y0 = window[0].y(), y1 = y0;
  for (const geom::Point2& p : window) {
    x0 = std::min(x0, p.x());
    x1 = std::max(x1, p.x());
    y0 = std::min(y0, p.y());
    y1 = std::max(y1, p.y());
  }
  const LineLayer& layer = it->second;
  for (const int id : layer.index->Query({x0, y0, x1, y1})) out.push_back(&layer.lines[id]);
  return out;
}

const geom::DevkitMapLayer* MapIndex::DevkitLayer(std::string_view name) const {
  const auto it = devkit_layers_.find(name);
  return it == devkit_layers_.end() ? nullptr : &it->second;
}

int MapIndex::LayerGroup(std::string_view name) const {
  for (std::size_t g = 0; g < layer_names_.size(); ++g)
    if (layer_names_[g] == name) return static_cast<int>(g);
  return -1;
}

const raster::PreparedSplineRaster& PreparedRasters::Spline(const scene::RasterMap& map) {
  std::lock_guard lock(mutex_);
  std::unique_ptr<raster::PreparedSplineRaster>& spline = splines_[&map];
  if (!spline) spline = std::make_unique<raster::PreparedSplineRaster>(RasterViewOf(map));
  return *spline;
}

// Returns are tested only against the boxes on their 2 m bucket, on a grid
// over the boxes' bounding spheres moved to the sweep's frame (one pass over
// the returns, bucketed from their floats as read; most fall on no box's
// bucket). Every return inside a box lies in its sphere (1 cm to spare), the
// sphere's square is widened to the floats outside it, and the bucket is
// monotone in the coordinate, so such a return's bucket is one of the box's:
// the answer is that of testing every return against every box.
std::vector<bool> BoxesHitByKeyframe(const scene::Sample& sample) {
  const std::size_t n = sample.boxes.size();
  std::vector<bool> hit(n, false);
  bool any_unknown = false;
  for (std::size_t b = 0; b < n; ++b) {
    hit[b] = sample.boxes[b].num_lidar_points > 0;
    any_unknown |= sample.boxes[b].num_lidar_points < 0;
  }
  const std::vector<Eigen::Vector3f>& points = sample.sweep.points;
  if (!any_unknown || points.empty()) return hit;
  const geom::Rigid3& world_from_points = sample.sweep.world_from_points;
  const geom::Rigid3 points_from_world = world_from_points.inverse();
  struct Candidate {
    std::size_t box;
    Eigen::Matrix3d box_from_world;
    double x_lo, x_hi, y_lo, y_hi;  // the bounding sphere's square, sweep frame
  };
  std::vector<Candidate> candidates;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
  for (std::size_t b = 0; b < n; ++b) {
    const scene::Box& box = sample.boxes[b];
    if (box.num_lidar_points >= 0) continue;
    const double reach =
        0.5 * std::sqrt(box.length_m * box.length_m + box.width_m * box.width_m +
                        box.height_m * box.height_m) + 0.01;
    const Eigen::Vector3d centre = points_from_world * box.center_world;
    const Candidate c{b, box.world_from_box_rotation.transpose(), centre.x() - reach,
                      centre.x() + reach, centre.y() - reach, centre.y() + reach};
    if (!(c.x_lo <= c.x_hi && c.y_lo <= c.y_hi)) continue;  // NaN: holds no return
    x0 = std::min(x0, c.x_lo), x1 = std::max(x1, c.x_hi);
    y0 = std::min(y0, c.y_lo), y1 = std::max(y1, c.y_hi);
    candidates.push_back(c);
  }
  if (candidates.empty()) return hit;
  // The grid in float, the returns' own type, widened outwards by a float
  // step so that every box's square, and so every return in it, stays inside.
  constexpr float kPerBucket = 0.5f;  // 2 m; exact
  constexpr float kInfF = std::numeric_limits<float>::infinity();
  const float fx0 = std::nextafter(static_cast<float>(x0), -kInfF);
  const float fy0 = std::nextafter(static_cast<float>(y0), -kInfF);
  const float x_span = (std::nextafter(static_cast<float>(x1), kInfF) - fx0) * kPerBucket;
  const float y_span = (std::nextafter(static_cast<float>(y1), kInfF) - fy0) * kPerBucket;
  const int cols = static_cast<int>(std::min(4095.0f, x_span)) + 1;
  const int rows = static_cast<int>(std::min(4095.0f, y_span)) + 1;
  const float cols_max = static_cast<float>(cols - 1), rows_max = static_cast<float>(rows - 1);
  const std::uint32_t num_buckets = static_cast<std::uint32_t>(rows) * static_cast<std::uint32_t>(cols);
  // Bucket of a coordinate: its offset from the grid's corner, clamped to the
  // grid (NaN to the first bucket), monotone. A return off the grid so lands
  // on an edge bucket, which is harmless: it lies in no box, and the exact
  // test says so.
  auto bucket_of = [](float v, float v0, float last) {
    const float t = (v - v0) * kPerBucket;
    const float above = t > 0 ? t : 0.0f;
    return static_cast<int>(above < last ? above : last);
  };
  // Per bucket, the candidates whose square touches it (CSR). A square's
  // ends are widened to floats outside it first.
  std::vector<std::uint32_t> start(static_cast<std::size_t>(num_buckets) + 1, 0);
  auto for_each_bucket = [&](const Candidate& c, auto visit) {
    const int c0 = bucket_of(std::nextafter(static_cast<float>(c.x_lo), -kInfF), fx0, cols_max);
    const int c1 = bucket_of(std::nextafter(static_cast<float>(c.x_hi), kInfF), fx0, cols_max);
    const int r0 = bucket_of(std::nextafter(static_cast<float>(c.y_lo), -kInfF), fy0, rows_max);
    const int r1 = bucket_of(std::nextafter(static_cast<float>(c.y_hi), kInfF), fy0, rows_max);
    for (int r = r0; r <= r1; ++r)
      for (int col = c0; col <= c1; ++col) visit(static_cast<std::size_t>(r) * cols + col);
  };
  for (const Candidate& c : candidates) for_each_bucket(c, [&](std::size_t k) { ++start[k + 1]; });
  for (std::size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
  std::vector<std::uint32_t> on_bucket(start.back());
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::uint32_t i = 0; i < candidates.size(); ++i)
      for_each_bucket(candidates[i], [&](std::size_t k) { on_bucket[fill[k]++] = i; });
  }
  std::size_t undecided = candidates.size();
  for (const Eigen::Vector3f& p : points) {
    const int c = bucket_of(p.x(), fx0, cols_max), r = bucket_of(p.y(), fy0, rows_max);
    const std::size_t k = static_cast<std::size_t>(r) * cols + c;
    for (std::uint32_t j = start[k]; j < start[k + 1]; ++j) {
      const Candidate& candidate = candidates[on_bucket[j]];
      if (hit[candidate.box]) continue;
      const scene::Box& box = sample.boxes[candidate.box];
      const Eigen::Vector3d w = world_from_points * p.cast<double>();
      const Eigen::Vector3d local = candidate.box_from_world * (w - box.center_world);
      if (std::abs(local.x()) <= 0.5 * box.length_m && std::abs(local.y()) <= 0.5 * box.width_m &&
          std::abs(local.z()) <= 0.5 * box.height_m) {
        hit[candidate.box] = true;
        if (--undecided == 0) return hit;
      }
    }
  }
  return hit;
}

LabelStats& LabelStats::operator+=(const LabelStats& o) {
  polygons_skipped_invalid += o.polygons_skipped_invalid;
  boxes_drawn += o.boxes_drawn;
  boxes_unmapped += o.boxes_unmapped;
  boxes_dropped_few_points += o.boxes_dropped_few_points;
  points_traced += o.points_traced;
  map_geometries_unclipped += o.map_geometries_unclipped;
  return *this;
}

geom::View CameraViewOf(const scene::Sample& sample, int camera_index, const GridSpec& grid) {
  BEV_CHECK(camera_index >= 0 && camera_index < static_cast<int>(sample.cameras.size()));
  return geom::CameraView(grid, sample.cameras[camera_index].world_from_camera);
}

geom::View GroundViewOf(const scene::Sample& sample, geom::ViewFrame frame,
                        const geom::GroundGrid& grid) {
  const geom::Rigid3 world_from_frame = frame == geom::ViewFrame::kLidar
                                            ? sample.world_from_ego * sample.ego_from_lidar
                                            : sample.world_from_ego;
  return geom::GroundView(frame, grid, world_from_frame);
}

SampleLabeler::SampleLabeler(const scene::Sample& sample, const LabelContext& context,
                             std::span<const geom::View> views, LabelStats* stats,
                             std::span<const int> view_cameras)
    : sample_(sample), context_(context), views_(views), stats_(stats),
      view_cameras_(view_cameras.begin(), view_cameras.end()) {
  BEV_CHECK(view_cameras_.empty() || view_cameras_.size() == views.size());
  for (const int c : view_cameras_) BEV_CHECK(c >= -1 && c < static_cast<int>(sample.cameras.size()));
  BEV_CHECK(context.layers != nullptr);
  // The layers of each box, once for every view: categories are matched
  // against the layer set's patterns here, not per label.
  box_bits_.reserve(sample.boxes.size());
  const std::vector<bool> seen =
      context.semantics == Semantics::kDefault ? BoxesHitByKeyframe(sample) : std::vector<bool>(sample.boxes.size());
  for (const scene::Box& box : sample.boxes) {
    BoxClass c = BoxClass::kDrawn;
    std::uint64_t bits = 0;
    if (context.min_lidar_points > 0 && box.num_lidar_points >= 0 &&
        box.num_lidar_points < context.min_lidar_points) {
      c = BoxClass::kFewPoints;
    } else if ((bits = context.layers->BoxLayers(box.category)) == 0) {
      c = BoxClass::kUnmapped;
      if (context.unmapped == UnmappedPolicy::kInvalid)
        bits = std::uint64_t{1} << context.layers->invalid_bit();
    }
    box_bits_.push_back({c, bits, c == BoxClass::kDrawn && seen[box_bits_.size()]});
  }
  if (context.semantics != Semantics::kDefault) return;
  std::vector<visibility::SweepView> sweeps;
  sweeps.push_back(
      {sample.sweep.points, sample.sweep.world_from_points, sample.sweep.origin_in_points});
  const int num_previous =
      std::min<int>(context.num_previous_sweeps, static_cast<int>(sample.previous_sweeps.size()));
  for (int i = 0; i < num_previous; ++i) {
    const scene::Sweep& s = sample.previous_sweeps[i];
    sweeps.push_back({s.points, s.world_from_points, s.origin_in_points});
  }
  // The trace grid is centred on the keyframe sensor; grow it (never shrink
  // it) to reach every view's corners: an ego grid's are 70.7 m away.
  visibility::TraceOptions trace = context.trace;
  const Eigen::Vector3d origin = sample.sweep.world_from_points * sample.sweep.origin_in_points;
  const double needed = HalfExtentCovering(views, origin.head<2>()) + trace.resolution_m;
  trace.half_extent_m = std::max(trace.half_extent_m, needed);
  // The keyframe's annotated obstacles hide what they hide whatever the
  // sweeps saw (the shadow rule; the ground trace ignores them).
  std::vector<visibility::ObstacleBox> obstacles;
  if (trace.rule == visibility::VisibilityRule::kShadow) {
    obstacles.reserve(sample.boxes.size());
    for (const scene::Box& box : sample.boxes)
      obstacles.push_back({geom::BoxFootprint(box.center_world, box.world_from_box_rotation,
                                              box.length_m, box.width_m, box.height_m),
                           box.center_world.z() - 0.5 * box.height_m,
                           box.center_world.z() + 0.5 * box.height_m});
    trace.keyframe_boxes = obstacles;
  }
  // Only the trace cells the views read are classified (Label() samples cell
  // centres through each view's world_from_plane), of a camera's view only
  // those in its field of view (Label() ANDs the rest away).
  std::vector<visibility::SampledGrid> sampled;
  std::vector<std::vector<visibility::ColumnSpan>> fov_spans;  // copies: the cache may evict
  fov_spans.reserve(views.size());  // no reallocation: cells_read points into them
  for (std::size_t v = 0; v < views.size(); ++v) {
    const geom::View& view = views[v];
    sampled.push_back({view.grid, view.world_from_plane, visibility::CellPoint::kCenter, {}});
    const int camera = view_cameras_.empty() ? -1 : view_cameras_[v];
    if (camera >= 0) {
      fov_spans.push_back(CameraFieldOfView(view.grid, sample.cameras[camera], visibility::CellPoint::kCenter).spans);
      sampled.back().cells_read = fov_spans.back();
    }
  }
  trace.sampled_grids = sampled;
  trace.classify_only_sampled_rows = true;  // observed_ is read only through them
  visibility::TraceStats trace_stats;
  observed_ = visibility::TraceObservations(sweeps, trace, &trace_stats);
  stats_->points_traced += trace_stats.num_traced;
}

template <typename Bits>
Grid<Bits> SampleLabeler::Label(int view_index, int camera_index) const {
  BEV_CHECK(view_index >= 0 && view_index < static_cast<int>(views_.size()));
  BEV_CHECK(camera_index >= -1 && camera_index < static_cast<int>(sample_.cameras.size()));
  const LayerSet& layers = *context_.layers;
  BEV_CHECK(layers.invalid_bit() < static_cast<int>(8 * sizeof(Bits)));
  // The trace read a camera view's field of view only: that camera's.
  BEV_CHECK(view_cameras_.empty() || view_cameras_[view_index] == camera_index);
  const geom::View& view = views_[view_index];
  const scene::Camera* camera = camera_index >= 0 ? &sample_.cameras[camera_index] : nullptr;
  // The paper's reference protocol is defined for camera views only,
  // BEVFusion's for lidar views.
  BEV_CHECK(context_.semantics != Semantics::kRoddick || camera != nullptr);
  BEV_CHECK(context_.semantics != Semantics::kBevfusion ||
            (camera == nullptr && view.frame == geom::ViewFrame::kLidar));
  const bool devkit = context_.semantics == Semantics::kBevfusion;
  const GridSpec& spec = view.grid;
  const geom::Affine2& world_from_plane = view.world_from_plane;
  const geom::Affine2 plane_from_world = world_from_plane.Inverse();
  const bool exact = context_.semantics == Semantics::kDefault;
  Canvas<Bits> canvas(spec, context_.semantics, layers.num_layers());

  if (devkit && context_.map != nullptr) {
    const double size_m = spec.rows * spec.resolution_m;
    DrawDevkitMapLayers(*context_.map, layers,
                        geom::BevfusionPatch({sample_.world_from_ego_wxyz, sample_.world_from_ego.translation()},
                                             {sample_.ego_from_lidar_wxyz, sample_.ego_from_lidar.translation()},
                                             size_m, spec.rows),
                        &canvas, stats_);
  }

  // Map polygons, layer by layer and source by source (a union's sources in
  // the order the layer set lists them).
  if (!devkit && context_.map != nullptr) {
    const geom::PolygonIndex& index = context_.map->polygons();
    const geom::Quad window = WorldWindow(spec, world_from_plane);
    for (int k = 0; k < layers.num_layers(); ++k)
      for (const std::string& source : layers.layers[k].sources.map_polygons) {
        const int group = context_.map->LayerGroup(source);
        if (group < 0) continue;
        const geom::PolygonQuery query = index.Query(group, window);
        stats_->polygons_skipped_invalid += query.num_invalid;
        const std::uint64_t bit = std::uint64_t{1} << k;
        const LayerSources& sources = layers.layers[k].sources;
        for (int id : query.ids) {
          if (!sources.where.empty() && !sources.MatchesRecord(context_.map->polygon_fields(id))) continue;
          if (exact) {  // no clipping needed: the exact fill ignores what is off the grid
            canvas.MapPolygon(MapPolygon(index.polygon(id), plane_from_world), bit);
          } else {
            for (const geom::Polygon2& part : index.ClipToQuad(id, window))
              canvas.MapPolygon(MapPolygon(part, plane_from_world), bit);
          }
        }
      }
  }

  // Map lines, widened by half the layer's width for the window test.
  if (!devkit && context_.map != nullptr) {
    for (int k = 0; k < layers.num_layers(); ++k) {
      const LayerSources& sources = layers.layers[k].sources;
      if (sources.map_lines.empty()) continue;
      const double grow = 0.5 * sources.line_width_m;
      GridSpec grown = spec;
      grown.x_min_m -= grow;
      grown.z_min_m -= grow;
      grown.cols += static_cast<int>(std::ceil(2 * grow / spec.resolution_m));
      grown.rows += static_cast<int>(std::ceil(2 * grow / spec.resolution_m));
      const geom::Quad window = WorldWindow(grown, world_from_plane);
      for (const std::string& source : sources.map_lines)
        for (const scene::MapLine* line : context_.map->LinesNear(source, window)) {
          if (!sources.MatchesRecord(line->fields)) continue;
          raster::Polyline plane;
          plane.reserve(line->world.size());
          for (const geom::Point2& p : line->world) plane.push_back(plane_from_world(p));
          canvas.Line(plane, sources.line_width_m, std::uint64_t{1} << k);
        }
    }
  }

  // Outlines of polygon unions (map_polygon_boundaries), drawn as lines: the
  // outline within the grid grown by half the width, so a ring just outside
  // still sets the cells it reaches and no cut edge of the union is drawn.
  if (!devkit && context_.map != nullptr) {
    for (int k = 0; k < layers.num_layers(); ++k) {
      const LayerSources& sources = layers.layers[k].sources;
      if (sources.map_polygon_boundaries.empty()) continue;
      const geom::Rect window =
          geom::Rect{spec.x_min_m, spec.z_min_m, spec.x_max_m(), spec.z_max_m()}.Grown(0.5 * sources.line_width_m);
      for (MapElement& element : LayerElementsInWindow(*context_.map, sources, k, view, window,
                                                       {.lines = false, .boundaries = true})) {
        if (element.line.closed) element.line.points.push_back(element.line.points.front());
        canvas.Line(element.line.points, sources.line_width_m, std::uint64_t{1} << k);
      }
    }
  }

  if (!devkit && sample_.raster_map != nullptr) {
    const scene::RasterMap& map = *sample_.raster_map;
    const std::uint64_t bits = layers.RasterLayers(map.layer);
    if (bits != 0) {
      if (exact) {
        canvas.OrMask(raster::ResampleRaster(RasterViewOf(map), Homogeneous(world_from_plane), spec,
                                             {context_.raster_sampling, raster::CellPoint::kCenter, 0.5}),
                      bits);
      } else {
        std::optional<PreparedRasters> local;
        PreparedRasters* prepared = context_.prepared_rasters;
        if (prepared == nullptr) prepared = &local.emplace();
        canvas.OrMask(raster::ResampleSpline(prepared->Spline(map), Homogeneous(world_from_plane),
                                             spec, raster::CellPoint::kCorner),
                      bits);
      }
    }
  }

  // BEVFusion's map targets have no boxes, and no INVALID cells to draw
  // unmapped ones into. The cells of the boxes the LiDAR hit are kept for
  // the visibility below (the default rule's): a footprint's spans are found
  // once for both.
  std::vector<raster::Span> seen_cells;
  thread_local std::vector<raster::Span> box_spans;
  for (std::size_t b = 0; !devkit && b < sample_.boxes.size(); ++b) {
    const BoxLayers& box = box_bits_[b];
    ++(box.kind == BoxClass::kDrawn      ? stats_->boxes_drawn
       : box.kind == BoxClass::kUnmapped ? stats_->boxes_unmapped
                                         : stats_->boxes_dropped_few_points);
    if (box.bits == 0 && !box.seen) continue;
    geom::Ring ring = BoxRing(sample_.boxes[b], camera, plane_from_world, context_.box_corners);
    if (!exact) {
      if (box.bits != 0) canvas.RoddickBox(ring, box.bits);
      continue;
    }
    box_spans.clear();
    raster::PolygonSpans(geom::Polygon2{std::move(ring), {}}, spec, &box_spans);
    if (box.bits != 0) canvas.OrSpans(box_spans, box.bits);
    if (box.seen) seen_cells.insert(seen_cells.end(), box_spans.begin(), box_spans.end());
  }

  // valid = in the field of view AND visible.
  Mask valid(spec, 1);
  const auto and_into = [&](const Mask& mask) { AndInto(mask, &valid); };
  const visibility::CellPoint point =
      exact ? visibility::CellPoint::kCenter : visibility::CellPoint::kCorner;
  if (camera != nullptr) {
    and_into(CameraFieldOfView(spec, *camera, point).mask);
  } else if (context_.fov_of_cameras) {
    Mask in_some_view(spec, 0);
    for (const scene::Camera& c : sample_.cameras) {
      const geom::Affine2 camera_from_world = geom::BevFromWorldAffine(c.world_from_camera);
      const geom::Affine2 camera_from_grid{camera_from_world.linear * world_from_plane.linear,
                                           camera_from_world(world_from_plane.translation)};
      visibility::MarkFieldOfView(spec, camera_from_grid, c.intrinsics(0, 0), c.intrinsics(0, 2),
                                  c.width_px, &in_some_view);
    }
    and_into(in_some_view);
  }
  if (exact) {
    // The trace's mask of this view (sampled_grids above: this spec, plane, centres).
    Mask observed = observed_->sampled[view_index];
    // An object the keyframe LiDAR hit was seen: its footprint's cells are
    // observed, though the ground under it (which the trace asks about) was not.
    BEV_CHECK(observed.spec() == spec);
    for (const raster::Span& s : seen_cells)
      std::fill(observed.row_data(s.row) + s.col_begin, observed.row_data(s.row) + s.col_end, std::uint8_t{1});
    and_into(observed);
  } else if (!devkit) {
    Mask visible = visibility::RoddickOcclusionMask(
        spec, sample_.sweep.points, camera->world_from_camera.inverse() * sample_.sweep.world_from_points);
    for (std::uint8_t& cell : std::span(visible.data(), visible.size())) cell = !cell;
    and_into(visible);
  }
  return std::move(canvas).Finish(valid);
}

template Grid<std::uint16_t> SampleLabeler::Label<std::uint16_t>(int, int) const;
template Grid<std::uint64_t> SampleLabeler::Label<std::uint64_t>(int, int) const;

LabelBits LabelCamera(const scene::Sample& sample, int camera_index, const GridSpec& grid,
                      const LabelContext& context, LabelStats* stats) {
  LabelStats local;
  const geom::View views[] = {CameraViewOf(sample, camera_index, grid)};
  const int cameras[] = {camera_index};
  const SampleLabeler labeler(sample, context, views, &local, cameras);
  LabelBits label = labeler.Label<std::uint16_t>(0, camera_index);
  if (stats != nullptr) *stats += local;
  return label;
}

std::vector<LabelBits> LabelSample(const scene::Sample& sample, const GridSpec& grid,
                                   const LabelContext& context, LabelStats* stats) {
  LabelStats local;
  std::vector<geom::View> views;
  std::vector<int> cameras;
  for (int i = 0; i < static_cast<int>(sample.cameras.size()); ++i) {
    views.push_back(CameraViewOf(sample, i, grid));
    cameras.push_back(i);
  }
  const SampleLabeler labeler(sample, context, views, &local, cameras);
  std::vector<LabelBits> labels;
  labels.reserve(sample.cameras.size());
  for (int i = 0; i < static_cast<int>(sample.cameras.size()); ++i)
    labels.push_back(labeler.Label<std::uint16_t>(i, i));
  if (stats != nullptr) *stats += local;
  return labels;
}

}  // namespace bev::labels
