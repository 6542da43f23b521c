#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/grid.h"
#include "core/grid_spec.h"
#include "geom/devkit_patch.h"
#include "geom/envelope_index.h"
#include "geom/polygon_index.h"
#include "geom/view.h"
#include "core/layer_set.h"
#include "raster/raster_resample.h"
#include "scene/sample.h"
#include "visibility/lidar_trace.h"

namespace bev::labels {

// Which label semantics (label-semantics.md, views-and-layers.md).
enum class Semantics {
  kDefault,  // bevforge: exact fills at cell centres, ray-traced LiDAR visibility
  kRoddick,  // the reference scripts pixel for pixel (camera views only)
  // BEVFusion's map targets bit for bit (LoadBEVSegmentation over the
  // nuscenes-devkit's get_map_mask): map polygons and lines only, square
  // lidar views centred on the sensor, no INVALID cells.
  kBevfusion,
};

// What an annotation whose category no layer takes becomes.
enum class UnmappedPolicy {
  kInvalid,  // its footprint is drawn into the INVALID bit (the reference does this)
  kDrop,     // ignored: its cells are background
};

// Which corners of a box make its footprint (the reference differs by dataset,
// but the label code never asks which dataset it has).
enum class BoxCornerRule {
  // The four bottom corners in world (x, y), through the view's plane map
  // (nuScenes reference; the bevforge default for both datasets).
  kBottomThroughBevAffine,
  // The four top-face corners moved into the camera frame by the full 3-D
  // camera_from_world, taking (x, z) (Argoverse reference, camera views).
  kTopThroughExtrinsic,
};

// The cubic-spline coefficients of the samples' raster maps (Argoverse
// drivable area), computed once per raster and shared by every label and
// thread: the reference recomputes them over the whole city for every label.
class PreparedRasters {
 public:
  const raster::PreparedSplineRaster& Spline(const scene::RasterMap& map);

 private:
  std::mutex mutex_;
  std::map<const scene::RasterMap*, std::unique_ptr<raster::PreparedSplineRaster>> splines_;
};

// One location's map polygons and lines, indexed once and shared by threads:
// one spatial index group per map layer name.
class MapIndex {
 public:
  // devkit_layers: also build every layer as the nuscenes-devkit does
  // (kBevfusion needs them; GEOS geometries cost memory nobody else needs).
  explicit MapIndex(const std::vector<scene::MapPolygon>& polygons,
                    std::vector<scene::MapLine> lines = {}, bool devkit_layers = false);
  const geom::PolygonIndex& polygons() const { return *index_; }
  // The map record token of polygon `id` of polygons() (may be empty).
  const std::string& polygon_token(int id) const { return polygon_tokens_[id]; }
  // The record fields of polygon `id` (what a layer's `where` tests).
  const std::vector<RecordField>& polygon_fields(int id) const { return polygon_fields_[id]; }
  // The index group of map layer `name`, or -1 when this map has none.
  int LayerGroup(std::string_view name) const;
  int num_invalid() const { return index_->num_invalid(); }
  // Lines of map layer `name` whose bounding box meets the window's, in map order.
  std::vector<const scene::MapLine*> LinesNear(std::string_view name, const geom::Quad& window) const;
  // Map layer `name` as the devkit builds it (polygon or line layer), or
  // nullptr when the map has no such layer or was built without them.
  const geom::DevkitMapLayer* DevkitLayer(std::string_view name) const;

 private:
  // One line layer: its lines in map order and their envelopes' tree.
  struct LineLayer {
    std::vector<scene::MapLine> lines;
    std::vector<geom::Envelope> envelopes;  // by line, until the tree is built
    std::unique_ptr<geom::EnvelopeIndex> index;
  };
  std::vector<std::string> layer_names_;  // group g = layer_names_[g]
  std::vector<std::string> polygon_tokens_;  // by polygon id (input order)
  std::vector<std::vector<RecordField>> polygon_fields_;
  std::unique_ptr<geom::PolygonIndex> index_;
  // Lines by layer name, spatially indexed like the polygons.
  std::map<std::string, LineLayer, std::less<>> lines_;
  std::map<std::string, geom::DevkitMapLayer, std::less<>> devkit_layers_;
};

// Run options and per-location resources of the labelling. The per-location
// pointers (map, prepared_rasters) are set per sample by the caller.
struct LabelContext {
  Semantics semantics = Semantics::kDefault;
  const LayerSet* layers = nullptr;  // required
  UnmappedPolicy unmapped = UnmappedPolicy::kInvalid;
  BoxCornerRule box_corners = BoxCornerRule::kBottomThroughBevAffine;
  // Boxes with a known num_lidar_points below this are dropped; 0 keeps all.
  // Boxes with an unknown count (-1) are always kept.
  int min_lidar_points = 0;
  // Ego/lidar views: also mark INVALID the cells outside every camera's
  // horizontal field of view (`--fov cameras`). Camera views always apply
  // their own camera's.
  bool fov_of_cameras = false;
  // kDefault visibility: trace options (the extent grows to cover the views
  // a sample is labelled in), and how many of the sample's previous_sweeps to
  // accumulate (they are already in the world frame).
  visibility::TraceOptions trace;
  int num_previous_sweeps = 0;
  // sample.raster_map, kDefault: sampled at cell centres by this rule, set
  // where the value >= 0.5. kRoddick: the prefiltered cubic spline at cell
  // corners, from `prepared_rasters` (a private one is built per call when
  // null, which is correct but slow).
  raster::RasterSampling raster_sampling = raster::RasterSampling::kBilinear;
  // Per location:
  const MapIndex* map = nullptr;  // nullptr = no map
  PreparedRasters* prepared_rasters = nullptr;
};

struct LabelStats {
  int polygons_skipped_invalid = 0;  // invalid map polygons met by a view window
  int boxes_drawn = 0;
  int boxes_unmapped = 0;  // drawn as INVALID or dropped, per `unmapped`
  int boxes_dropped_few_points = 0;
  int points_traced = 0;  // kDefault: returns the trace used (TraceStats::num_traced)
  int map_geometries_unclipped = 0;  // kBevfusion: GEOS could not clip them (invalid polygons)

  LabelStats& operator+=(const LabelStats& o);
};

// A label of up to 63 layers + INVALID; LabelBits (16-bit) when it fits.
using WideLabelBits = Grid<std::uint64_t>;

// The views of a sample.
geom::View CameraViewOf(const scene::Sample& sample, int camera_index, const GridSpec& grid);
// frame kEgo: world_from_ego at the keyframe; kLidar: world_from_ego * ego_from_lidar.
geom::View GroundViewOf(const scene::Sample& sample, geom::ViewFrame frame,
                        const geom::GroundGrid& grid);

// Which boxes the keyframe LiDAR hit, per sample.boxes entry: the
// annotation's own point count where the dataset records one (nuScenes
// num_lidar_pts > 0), otherwise (-1, Argoverse) whether a keyframe return
// lies inside the box (|local| <= half its size on every axis), the return
// moved to the world frame in double. O(returns + boxes).
std::vector<bool> BoxesHitByKeyframe(const scene::Sample& sample);

// Labels one sample in any number of views, sharing the work the views have in
// common (the LiDAR trace, traced far enough to cover every view given here).
//
// Cell value: bit k = layer k of context.layers, bit layers->invalid_bit() =
// INVALID = unmapped box footprints OR (camera views) outside the camera's
// horizontal field of view OR not observed by the LiDAR (kDefault: ray-traced
// ground visibility, except that the footprint of a drawn box the keyframe
// LiDAR hit is observed: the cell holds that object, which was seen, though
// the ground under it was not; kRoddick: the reference's angular max-depth
// bins) OR (ground views with fov_of_cameras) outside every camera's field
// of view.
// One skeleton for every view and semantics: each source (map polygons,
// boxes, raster, visibility) applies the rule of context.semantics.
class SampleLabeler {
 public:
  // `sample` and `views` must outlive the labeler (the context is copied);
  // counts are ADDED to *stats. view_cameras[v], when given: the camera
  // views[v] belongs to (-1: a ground view), whose field of view then limits
  // the cells of that view the trace classifies and reads (the same labels,
  // less work); Label(v, camera) must then name that camera.
  SampleLabeler(const scene::Sample& sample, const LabelContext& context,
                std::span<const geom::View> views, LabelStats* stats,
                std::span<const int> view_cameras = {});
  // The label in views[v]; `camera_index` is the camera a camera view belongs
  // to (its field of view, and kRoddick's occlusion), -1 for ground views.
  // Bits must hold layers + INVALID (BEV_CHECK).
  template <typename Bits>
  Grid<Bits> Label(int view, int camera_index) const;

 private:
  enum class BoxClass { kDrawn, kUnmapped, kFewPoints };
  struct BoxLayers {
    BoxClass kind;
    std::uint64_t bits;  // layers to draw it into (INVALID for unmapped), 0 = none
    bool seen = false;   // kDefault, drawn boxes: the keyframe LiDAR hit it (its cells are observed)
  };

  const scene::Sample& sample_;
  const LabelContext context_;  // a copy: callers pass temporaries
  std::span<const geom::View> views_;
  LabelStats* stats_;
  std::vector<int> view_cameras_;  // per view, or empty
  std::vector<BoxLayers> box_bits_;  // per sample.boxes
  std::optional<visibility::ObservationGrid> observed_;  // kDefault only
};

extern template Grid<std::uint16_t> SampleLabeler::Label<std::uint16_t>(int, int) const;
extern template Grid<std::uint64_t> SampleLabeler::Label<std::uint64_t>(int, int) const;

// Camera camera_index of `sample` on `grid` (the paper's label).
LabelBits LabelCamera(const scene::Sample& sample, int camera_index, const GridSpec& grid,
                      const LabelContext& context, LabelStats* stats = nullptr);

// All cameras of `sample`, in sample.cameras order, sharing the trace; the
// results equal LabelCamera's.
std::vector<LabelBits> LabelSample(const scene::Sample& sample, const GridSpec& grid,
                                   const LabelContext& context, LabelStats* stats = nullptr);

}  // namespace bev::labels
