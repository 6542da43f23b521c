#pragma once

#include <memory>
#include <span>

#include "geom/polygon.h"
#include "geom/pose.h"

namespace bev::splits {

// The camera-frame rectangle a BEV label covers (label-semantics.md): x right
// in [x_min_m, x_max_m], z forward in [z_min_m, z_max_m], metres.
struct GroundRect {
  double x_min_m = -25.0;
  double x_max_m = 25.0;
  double z_min_m = 1.0;
  double z_max_m = 50.0;
};

// The rectangle's four corners in world x, y (metres), through the label code's
// 2-D reduction of world_from_camera: rows x, y and columns x, z, translation
// (camera pitch and roll are not removed, height is ignored). Corner order
// (x_min,z_min), (x_max,z_min), (x_max,z_max), (x_min,z_max); its orientation
// depends on the pose and does not matter to Region.
geom::Ring CameraGroundQuad(const geom::Rigid3& world_from_camera, const GroundRect& rect = {});

// An axis-aligned box in world x, y; empty when min > max.
struct Bounds2 {
  double min_x = 1, min_y = 1, max_x = 0, max_y = 0;
  bool empty() const { return min_x > max_x || min_y > max_y; }
  bool Intersects(const Bounds2& other) const {
    return !empty() && !other.empty() && min_x <= other.max_x && other.min_x <= max_x &&
           min_y <= other.max_y && other.min_y <= max_y;
  }
};

// A planar area in world x, y (metres): a union of polygons, held as an
// immutable GEOS geometry that copies share. Each operation uses the calling
// thread's GEOS context; GEOS caches inside geometries, so do not use one
// Region from several threads at once.
class Region {
 public:
  // The empty region.
  Region();

  // The union of `rings` (each a simple polygon, either orientation). Rings
  // with fewer than 3 vertices or zero area add nothing; a self-intersecting
  // ring is repaired by GEOS' MakeValid before the union.
  static Region UnionOfRings(std::span<const geom::Ring> rings);
  // The union of regions.
  static Region UnionOf(std::span<const Region> regions);

  Region Intersection(const Region& other) const;
  // Area of this ∩ other, m²; 0 without a GEOS call when the bounds are apart.
  double IntersectionAreaM2(const Region& other) const;
  double AreaM2() const;
  bool empty() const;
  const Bounds2& bounds() const { return bounds_; }

 private:
  struct Geometry;
  explicit Region(std::shared_ptr<const Geometry> geometry);
  std::shared_ptr<const Geometry> geometry_;
  Bounds2 bounds_;
};

}  // namespace bev::splits
