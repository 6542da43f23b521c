#pragma once

#include <array>
#include <functional>
#include <memory>
#include <vector>

#include "geom/polygon.h"
#include "geom/pose.h"

struct GEOSGeom_t;  // geos_c.h's GEOSGeometry

namespace bev::geom {

// nuscenes-devkit's map patch geometry, as BEVFusion's map targets call it
// (LoadBEVSegmentation -> NuScenesMapExplorer.get_map_mask), reproduced
// operation by operation: the same GEOS intersections, and every coordinate
// transform with shapely 1.8's arithmetic (views-and-layers.md, "The BEVFusion
// map protocol", steps 1, 2 and 4). Only the square patches BEVFusion uses.
struct DevkitPatch {
  double center_x = 0;   // patch centre in the map frame: the float32 pose
  double center_y = 0;   // translation's x, y, held exactly as doubles
  double angle_deg = 0;  // patch_angle: the heading, degrees
  double size_m = 100;   // patch height = width
  int canvas_px = 200;   // canvas height = width
};

// A pose as a dataset records it: rotation [w, x, y, z] (not renormalised),
// translation.
struct RecordedPose {
  std::array<double, 4> wxyz{1, 0, 0, 0};
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

// BEVFusion's patch for a LiDAR pose (step 1): each rotation matrix as
// pyquaternion computes it in double (normalised only when |q|^2 is more than
// 1e-14 from 1; Q * conj(Q)^T summed in order), rounded to float32 with the
// translation; lidar2global = ego2global * lidar2ego in float32 arithmetic;
// the heading in double from those float32 entries.
DevkitPatch BevfusionPatch(const RecordedPose& world_from_ego, const RecordedPose& ego_from_lidar,
                           double size_m, int canvas_px);

// One map layer's geometries as the devkit builds them (shapely over GEOS),
// made once per location and shared by threads.
class DevkitMapLayer {
 public:
  // Polygons in map order: exterior minus holes (empty holes dropped, as the
  // devkit's extract_polygon does). keep_invalid: every polygon (the devkit
  // does this for drivable_area); otherwise only GEOS-valid ones. A polygon
  // GEOS cannot build (a ring of fewer than 3 distinct points) is left out:
  // the devkit raises on it.
  static DevkitMapLayer Polygons(const std::vector<Polygon2>& polygons, bool keep_invalid);
  // Lines in map order (open polylines; fewer than 2 vertices are left out).
  static DevkitMapLayer Lines(const std::vector<std::vector<Point2>>& lines);

  DevkitMapLayer(DevkitMapLayer&&) noexcept;
  DevkitMapLayer& operator=(DevkitMapLayer&&) noexcept;
  ~DevkitMapLayer();

  int size() const { return static_cast<int>(geometries_.size()); }

  // Canvas coordinates (x = column, y = row, pixels) of one map polygon in
  // the patch: the polygons GEOS returns, rings closed as GEOS gives them.
  struct CanvasPolygons {
    std::vector<Ring> exteriors;
    std::vector<Ring> holes;
  };
  // For each polygon meeting the patch, in map order (steps 2 and 4): clip to
  // the rotated patch, rotate by -angle about the centre, translate to it,
  // clip to the local box, shift by size/2, scale to the canvas. Returns how
  // many polygons GEOS failed to clip (an invalid polygon may make it throw;
  // the devkit raises there): they draw nothing.
  int ForEachPolygon(const DevkitPatch& patch, const std::function<void(const CanvasPolygons&)>& visit) const;
  // The same steps for lines: each part of each clipped line (a point where a
  // line only touches the patch is a part of one vertex).
  int ForEachLinePart(const DevkitPatch& patch,
                      const std::function<void(const std::vector<Point2>&)>& visit) const;

 private:
  struct Geometry {
    GEOSGeom_t* geometry = nullptr;  // owned
    double x_min = 0, y_min = 0, x_max = 0, y_max = 0;  // its envelope
  };
  explicit DevkitMapLayer(std::vector<Geometry> geometries);
  template <typename Visit>
  int Clip(const DevkitPatch& patch, bool polygons, Visit&& visit) const;
  std::vector<Geometry> geometries_;
};

}  // namespace bev::geom
