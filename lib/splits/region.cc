#include "splits/region.h"

#include <geos_c.h>

#include <vector>

#include "core/check.h"
#include "geom/geos_context.h"

namespace bev::splits {
namespace {

GEOSContextHandle_t Context() { return geom::ThreadGeosContext(); }

// A GEOS polygon from an open ring; nullptr for a degenerate ring.
GEOSGeometry* MakePolygon(GEOSContextHandle_t ctx, const geom::Ring& ring) {
  if (ring.size() < 3) return nullptr;
  std::vector<double> xy;
  xy.reserve(2 * (ring.size() + 1));
  for (const geom::Point2& p : ring) {
    xy.push_back(p.x());
    xy.push_back(p.y());
  }
  xy.push_back(ring.front().x());
  xy.push_back(ring.front().y());
  GEOSCoordSequence* seq = GEOSCoordSeq_copyFromBuffer_r(ctx, xy.data(), ring.size() + 1, 0, 0);
  if (seq == nullptr) return nullptr;
  GEOSGeometry* shell = GEOSGeom_createLinearRing_r(ctx, seq);  // owns seq even on failure
  if (shell == nullptr) return nullptr;
  GEOSGeometry* polygon = GEOSGeom_createPolygon_r(ctx, shell, nullptr, 0);
  if (polygon == nullptr) return nullptr;
  if (GEOSisValid_r(ctx, polygon) != 1) {
    // A pose that folds the quad (a camera looking straight down) makes a bow
    // tie; its valid repair keeps the area it really covers.
    GEOSGeometry* fixed = GEOSMakeValid_r(ctx, polygon);
    GEOSGeom_destroy_r(ctx, polygon);
    polygon = fixed;
  }
  return polygon;
}

Bounds2 BoundsOf(GEOSContextHandle_t ctx, const GEOSGeometry* g) {
  Bounds2 b;
  if (g == nullptr || GEOSisEmpty_r(ctx, g) == 1) return b;
  BEV_CHECK(GEOSGeom_getXMin_r(ctx, g, &b.min_x) == 1 && GEOSGeom_getYMin_r(ctx, g, &b.min_y) == 1 &&
            GEOSGeom_getXMax_r(ctx, g, &b.max_x) == 1 && GEOSGeom_getYMax_r(ctx, g, &b.max_y) == 1);
  return b;
}

// Unary union of `parts` (ownership taken); nullptr when there are none.
GEOSGeometry* UnionOwned(GEOSContextHandle_t ctx, std::vector<GEOSGeometry*> parts) {
  if (parts.empty()) return nullptr;
  GEOSGeometry* collection = GEOSGeom_createCollection_r(
      ctx, GEOS_GEOMETRYCOLLECTION, parts.data(), static_cast<unsigned>(parts.size()));
  BEV_CHECK(collection != nullptr);
  GEOSGeometry* united = GEOSUnaryUnion_r(ctx, collection);
  GEOSGeom_destroy_r(ctx, collection);
  BEV_CHECK(united != nullptr);
  return united;
}

}  // namespace

struct Region::Geometry {
  explicit Geometry(GEOSGeometry* g) : geometry(g) {}
  ~Geometry() {
    if (geometry != nullptr) GEOSGeom_destroy_r(Context(), geometry);
  }
  Geometry(const Geometry&) = delete;
  Geometry& operator=(const Geometry&) = delete;
  GEOSGeometry* geometry;  // never nullptr
};

geom::Ring CameraGroundQuad(const geom::Rigid3& world_from_camera, const GroundRect& rect) {
  const Eigen::Matrix4d m = world_from_camera.matrix();
  const auto to_world = [&](double x, double z) {
    return geom::Point2(m(0, 0) * x + m(0, 2) * z + m(0, 3), m(1, 0) * x + m(1, 2) * z + m(1, 3));
  };
  return {to_world(rect.x_min_m, rect.z_min_m), to_world(rect.x_max_m, rect.z_min_m),
          to_world(rect.x_max_m, rect.z_max_m), to_world(rect.x_min_m, rect.z_max_m)};
}

Region::Region() = default;

Region::Region(std::shared_ptr<const Geometry> geometry) : geometry_(std::move(geometry)) {
  if (geometry_) bounds_ = BoundsOf(Context(), geometry_->geometry);
}

Region Region::UnionOfRings(std::span<const geom::Ring> rings) {
  GEOSContextHandle_t ctx = Context();
  std::vector<GEOSGeometry*> parts;
  parts.reserve(rings.size());
  for (const geom::Ring& ring : rings)
    if (GEOSGeometry* polygon = MakePolygon(ctx, ring)) parts.push_back(polygon);
  GEOSGeometry* united = UnionOwned(ctx, std::move(parts));
  if (united == nullptr) return Region();
  return Region(std::make_shared<const Geometry>(united));
}

Region Region::UnionOf(std::span<const Region> regions) {
  GEOSContextHandle_t ctx = Context();
  std::vector<GEOSGeometry*> parts;
  for (const Region& region : regions)
    if (region.geometry_) parts.push_back(GEOSGeom_clone_r(ctx, region.geometry_->geometry));
  GEOSGeometry* united = UnionOwned(ctx, std::move(parts));
  if (united == nullptr) return Region();
  return Region(std::make_shared<const Geometry>(united));
}

Region Region::Intersection(const Region& other) const {
  if (!bounds_.Intersects(other.bounds_)) return Region();
  GEOSGeometry* g = GEOSIntersection_r(Context(), geometry_->geometry, other.geometry_->geometry);
  BEV_CHECK(g != nullptr);
  return Region(std::make_shared<const Geometry>(g));
}

double Region::IntersectionAreaM2(const Region& other) const {
  if (!bounds_.Intersects(other.bounds_)) return 0.0;
  return Intersection(other).AreaM2();
}

double Region::AreaM2() const {
  if (!geometry_) return 0.0;
  double area = 0.0;
  BEV_CHECK(GEOSArea_r(Context(), geometry_->geometry, &area) == 1);
  return area;
}

bool Region::empty() const { return !geometry_ || GEOSisEmpty_r(Context(), geometry_->geometry) == 1; }

}  // namespace bev::splits
