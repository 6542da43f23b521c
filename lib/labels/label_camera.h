#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "core/class_list.h"
#include "core/grid.h"
#include "core/grid_spec.h"
#include "geom/polygon_index.h"
#include "raster/raster_resample.h"
#include "scene/sample.h"
#include "visibility/lidar_trace.h"

namespace bev::labels {

// Which label semantics (label-semantics.md).
enum class Semantics {
  kDefault,  // bevforge: exact fills at cell centres, ray-traced LiDAR visibility
  kRoddick,  // the reference scripts pixel for pixel: corners, fillConvexPoly, angular bins
};

// What an annotation of an unmapped category becomes.
enum class UnmappedPolicy {
  kInvalid,  // its footprint is drawn into the INVALID bit (the reference does this)
  kDrop,     // ignored: its cells are background
};

// Which corners of a box make its footprint (the reference differs by dataset,
// but the label code never asks which dataset it has).
enum class BoxCornerRule {
  // The four bottom corners in world (x, y), through the inverse camera-BEV
  // affine (nuScenes reference; the bevforge default for both datasets).
  kBottomThroughBevAffine,
  // The four top-face corners moved into the camera frame by the full 3-D
  // camera_from_world, taking (x, z) (Argoverse reference).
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

struct LabelContext {
  GridSpec grid;
  Semantics semantics = Semantics::kDefault;
  ClassList classes = kNuScenesClasses;
  UnmappedPolicy unmapped = UnmappedPolicy::kInvalid;
  BoxCornerRule box_corners = BoxCornerRule::kBottomThroughBevAffine;
  // Boxes with a known num_lidar_points below this are dropped; 0 keeps all.
  // Boxes with an unknown count (-1) are always kept.
  int min_lidar_points = 0;
  // The location's map polygons (class_index into `classes`); nullptr = no map.
  const geom::PolygonIndex* map_index = nullptr;
  // kDefault visibility: trace options, and how many of the sample's
  // previous_sweeps to accumulate (they are already in the world frame).
  visibility::TraceOptions trace;
  int num_previous_sweeps = 0;
  // sample.raster_map, kDefault: sampled at cell centres by this rule, set
  // where the value >= 0.5. kRoddick: the prefiltered cubic spline at cell
  // corners, from `prepared_rasters` (a private one is built per call when
  // null, which is correct but slow).
  raster::RasterSampling raster_sampling = raster::RasterSampling::kBilinear;
  PreparedRasters* prepared_rasters = nullptr;
};

struct LabelStats {
  int polygons_skipped_invalid = 0;  // invalid map polygons met by a camera window
  int boxes_drawn = 0;
  int boxes_unmapped = 0;  // drawn as INVALID or dropped, per `unmapped`
  int boxes_dropped_few_points = 0;
  int points_traced = 0;  // kDefault: returns the trace used (TraceStats::num_traced)

  LabelStats& operator+=(const LabelStats& o);
};

// The label of camera `camera_index` of `sample` on `context.grid`:
// bit c = class c of context.classes, bit classes.invalid_bit() = INVALID =
// unmapped footprints OR outside the horizontal field of view OR not observed
// by the LiDAR (kDefault: ray-traced ground visibility; kRoddick: angular max
// depth bins). Counts are ADDED to *stats when given.
// sample.raster_map (Argoverse drivable area) is drawn into its class layer.
LabelBits LabelCamera(const scene::Sample& sample, int camera_index, const LabelContext& context,
                      LabelStats* stats = nullptr);

// All cameras of `sample`, in sample.cameras order. Work shared by the cameras
// (the LiDAR trace) is done once, so this is cheaper than calling LabelCamera
// per camera; the results are identical.
std::vector<LabelBits> LabelSample(const scene::Sample& sample, const LabelContext& context,
                                   LabelStats* stats = nullptr);

// The polygon index of one location's map, built once and shared by threads.
std::unique_ptr<geom::PolygonIndex> BuildMapIndex(const std::vector<scene::MapPolygon>& polygons);

}  // namespace bev::labels
