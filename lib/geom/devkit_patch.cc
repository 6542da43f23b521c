#include "geom/devkit_patch.h"

#include <geos_c.h>

#include <cmath>
#include <cstdio>
#include <utility>

#include "core/check.h"
#include "geom/geos_context.h"
#include "geom/geos_geometry.h"

// Built with -ffp-contract=off (lib/CMakeLists.txt): every product and sum
// below is rounded on its own, as numpy and CPython round them.

namespace bev::geom {
namespace {

// shapely 1.8 affine_transform of one 2-D coordinate: xp = a*x + b*y + xoff,
// yp = d*x + e*y + yoff, left to right in double.
struct Affine {
  double a, b, d, e, xoff, yoff;
  void Apply(double* x, double* y) const {
    const double xp = a * *x + b * *y + xoff;
    const double yp = d * *x + e * *y + yoff;
    *x = xp;
    *y = yp;
  }
};

// shapely 1.8 affinity.rotate(geom, angle_deg, origin=(x0, y0), use_radians=False).
Affine Rotation(double angle_deg, double x0, double y0) {
  const double angle = angle_deg * M_PI / 180.0;  // (angle * pi) / 180.0, as Python evaluates it
  double cosp = std::cos(angle);
  double sinp = std::sin(angle);
  if (std::abs(cosp) < 2.5e-16) cosp = 0.0;
  if (std::abs(sinp) < 2.5e-16) sinp = 0.0;
  return {cosp, -sinp, sinp, cosp, x0 - x0 * cosp + y0 * sinp, y0 - x0 * sinp - y0 * cosp};
}

Affine Translation(double dx, double dy) { return {1.0, 0.0, 0.0, 1.0, dx, dy}; }

// affinity.scale(geom, xfact, yfact, origin=(0, 0)).
Affine Scale(double xfact, double yfact) { return {xfact, 0.0, 0.0, yfact, 0 - 0 * xfact, 0 - 0 * yfact}; }

int ApplyAffine(double* x, double* y, void* userdata) {
  static_cast<const Affine*>(userdata)->Apply(x, y);
  return 1;
}

// A geometry owned in this thread's context.
struct Owned {
  GEOSGeometry* g = nullptr;
  explicit Owned(GEOSGeometry* geometry) : g(geometry) {}
  Owned(const Owned&) = delete;
  Owned& operator=(const Owned&) = delete;
  Owned(Owned&& o) noexcept : g(std::exchange(o.g, nullptr)) {}
  Owned& operator=(Owned&& o) noexcept {
    std::swap(g, o.g);
    return *this;
  }
  ~Owned() {
    if (g != nullptr) GEOSGeom_destroy_r(ThreadGeosContext(), g);
  }
  GEOSGeometry* release() { return std::exchange(g, nullptr); }
};

Owned Transformed(const GEOSGeometry* g, const Affine& affine) {
  Owned out(GEOSGeom_transformXY_r(ThreadGeosContext(), g, &ApplyAffine,
                                   const_cast<Affine*>(&affine)));
  BEV_CHECK(out.g != nullptr);
  return out;
}

// shapely's box(minx, miny, maxx, maxy) (counter-clockwise from (maxx, miny)),
// each vertex through `affine`.
Owned Box(double minx, double miny, double maxx, double maxy, const Affine& affine) {
  GEOSContextHandle_t ctx = ThreadGeosContext();
  Polygon2 box{{Point2(maxx, miny), Point2(maxx, maxy), Point2(minx, maxy), Point2(minx, miny)}, {}};
  for (Point2& p : box.exterior) affine.Apply(&p.x(), &p.y());
  Owned polygon(MakeGeosPolygon(ctx, box));
  BEV_CHECK(polygon.g != nullptr);
  return polygon;
}

std::vector<Point2> Coordinates(GEOSContextHandle_t ctx, const GEOSGeometry* g) {
  const GEOSCoordSequence* seq = GEOSGeom_getCoordSeq_r(ctx, g);
  unsigned n = 0;
  GEOSCoordSeq_getSize_r(ctx, seq, &n);
  std::vector<Point2> points(n);
  for (unsigned i = 0; i < n; ++i) GEOSCoordSeq_getXY_r(ctx, seq, i, &points[i].x(), &points[i].y());
  return points;
}

void CollectPolygons(GEOSContextHandle_t ctx, const GEOSGeometry* g, DevkitMapLayer::CanvasPolygons* out) {
  switch (GEOSGeomTypeId_r(ctx, g)) {
    case GEOS_POLYGON: {
      out->exteriors.push_back(Coordinates(ctx, GEOSGetExteriorRing_r(ctx, g)));
      const int holes = GEOSGetNumInteriorRings_r(ctx, g);
      for (int h = 0; h < holes; ++h) out->holes.push_back(Coordinates(ctx, GEOSGetInteriorRingN_r(ctx, g, h)));
      break;
    }
    case GEOS_MULTIPOLYGON:
    case GEOS_GEOMETRYCOLLECTION: {
      // A collection's lines and points (a patch touching a polygon) have no
      // rings: the devkit fails on them; they draw nothing here.
      const int parts = GEOSGetNumGeometries_r(ctx, g);
      for (int i = 0; i < parts; ++i) CollectPolygons(ctx, GEOSGetGeometryN_r(ctx, g, i), out);
      break;
    }
    default:
      break;
  }
}

void CollectLineParts(GEOSContextHandle_t ctx, const GEOSGeometry* g,
                      const std::function<void(const std::vector<Point2>&)>& visit) {
  switch (GEOSGeomTypeId_r(ctx, g)) {
    case GEOS_POINT:
    case GEOS_LINESTRING:
    case GEOS_LINEARRING:
      if (!GEOSisEmpty_r(ctx, g)) visit(Coordinates(ctx, g));
      break;
    case GEOS_MULTIPOINT:
    case GEOS_MULTILINESTRING:
    case GEOS_GEOMETRYCOLLECTION: {
      const int parts = GEOSGetNumGeometries_r(ctx, g);
      for (int i = 0; i < parts; ++i) CollectLineParts(ctx, GEOSGetGeometryN_r(ctx, g, i), visit);
      break;
    }
    default:
      break;
  }
}

void Envelope(GEOSContextHandle_t ctx, const GEOSGeometry* g, double* x0, double* y0, double* x1, double* y1) {
  BEV_CHECK(GEOSGeom_getXMin_r(ctx, g, x0) == 1 && GEOSGeom_getYMin_r(ctx, g, y0) == 1 &&
            GEOSGeom_getXMax_r(ctx, g, x1) == 1 && GEOSGeom_getYMax_r(ctx, g, y1) == 1);
}

float F32(double v) { return static_cast<float>(v); }

// pyquaternion's Quaternion(q).rotation_matrix: _normalise() (only when not
// unit within 1e-14), then the lower-right 3x3 of
// _q_matrix() @ _q_bar_matrix().T, each entry summed over k in order.
Eigen::Matrix3d PyquaternionMatrix(std::array<double, 4> q) {
  const double sum_of_squares = ((q[0] * q[0] + q[1] * q[1]) + q[2] * q[2]) + q[3] * q[3];
  if (!(std::abs(1.0 - sum_of_squares) < 1e-14)) {
    const double n = std::sqrt(sum_of_squares);
    if (n > 0)
      for (double& v : q) v /= n;
  }
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double qm[4][4] = {{w, -x, -y, -z}, {x, w, -z, y}, {y, z, w, -x}, {z, -y, x, w}};
  const double qb[4][4] = {{w, -x, -y, -z}, {x, w, z, -y}, {y, -z, w, x}, {z, y, -x, w}};
  Eigen::Matrix3d r;
  for (int i = 1; i < 4; ++i)
    for (int j = 1; j < 4; ++j) {
      double sum = 0.0;
      for (int k = 0; k < 4; ++k) sum += qm[i][k] * qb[j][k];
      r(i - 1, j - 1) = sum;
    }
  return r;
}

}  // namespace

DevkitPatch BevfusionPatch(const RecordedPose& world_from_ego, const RecordedPose& ego_from_lidar,
                           double size_m, int canvas_px) {
  // Rows 0..2 of the 4x4 float32 matrices; row 3 is (0, 0, 0, 1).
  const Eigen::Matrix3d re = PyquaternionMatrix(world_from_ego.wxyz);
  const Eigen::Matrix3d rl = PyquaternionMatrix(ego_from_lidar.wxyz);
  float e[3][4], l[4][4];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      e[i][j] = F32(re(i, j));
      l[i][j] = F32(rl(i, j));
    }
    e[i][3] = F32(world_from_ego.translation(i));
    l[i][3] = F32(ego_from_lidar.translation(i));
  }
  for (int j = 0; j < 4; ++j) l[3][j] = j == 3 ? 1.0f : 0.0f;
  // lidar2global = ego2global @ lidar2ego, each entry summed over k in order.
  float m[3][4];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) {
      float sum = 0.0f;
      for (int k = 0; k < 4; ++k) sum += e[i][k] * l[k][j];
      m[i][j] = sum;
    }
  DevkitPatch patch;
  patch.center_x = m[0][3];
  patch.center_y = m[1][3];
  // v = R @ [1, 0, 0] promotes to double: the first column, exactly.
  const double yaw = std::atan2(static_cast<double>(m[1][0]), static_cast<double>(m[0][0]));
  patch.angle_deg = yaw / M_PI * 180;
  patch.size_m = size_m;
  patch.canvas_px = canvas_px;
  return patch;
}

DevkitMapLayer::DevkitMapLayer(std::vector<Geometry> geometries) : geometries_(std::move(geometries)) {}
DevkitMapLayer::DevkitMapLayer(DevkitMapLayer&& o) noexcept : geometries_(std::move(o.geometries_)) {}
DevkitMapLayer& DevkitMapLayer::operator=(DevkitMapLayer&& o) noexcept {
  std::swap(geometries_, o.geometries_);
  return *this;
}
DevkitMapLayer::~DevkitMapLayer() {
  for (Geometry& g : geometries_) GEOSGeom_destroy_r(ThreadGeosContext(), g.geometry);
}

DevkitMapLayer DevkitMapLayer::Polygons(const std::vector<Polygon2>& polygons, bool keep_invalid) {
  GEOSContextHandle_t ctx = ThreadGeosContext();
  std::vector<Geometry> out;
  for (const Polygon2& polygon : polygons) {
    Polygon2 devkit{polygon.exterior, {}};
    for (const Ring& hole : polygon.holes)
      if (!hole.empty()) devkit.holes.push_back(hole);  // extract_polygon adds only non-empty holes
    Owned geometry(MakeGeosPolygon(ctx, devkit));
    if (geometry.g == nullptr) continue;
    if (!keep_invalid && GEOSisValid_r(ctx, geometry.g) != 1) continue;
    Geometry g;
    Envelope(ctx, geometry.g, &g.x_min, &g.y_min, &g.x_max, &g.y_max);
    g.geometry = geometry.release();
    out.push_back(g);
  }
  return DevkitMapLayer(std::move(out));
}

DevkitMapLayer DevkitMapLayer::Lines(const std::vector<std::vector<Point2>>& lines) {
  GEOSContextHandle_t ctx = ThreadGeosContext();
  std::vector<Geometry> out;
  for (const std::vector<Point2>& line : lines) {
    if (line.size() < 2) continue;
    GEOSCoordSequence* seq = GEOSCoordSeq_create_r(ctx, static_cast<unsigned>(line.size()), 2);
    for (unsigned i = 0; i < line.size(); ++i) GEOSCoordSeq_setXY_r(ctx, seq, i, line[i].x(), line[i].y());
    Owned geometry(GEOSGeom_createLineString_r(ctx, seq));
    if (geometry.g == nullptr) continue;
    Geometry g;
    Envelope(ctx, geometry.g, &g.x_min, &g.y_min, &g.x_max, &g.y_max);
    g.geometry = geometry.release();
    out.push_back(g);
  }
  return DevkitMapLayer(std::move(out));
}

template <typename Visit>
int DevkitMapLayer::Clip(const DevkitPatch& patch, bool polygons, Visit&& visit) const {
  int failed = 0;
  GEOSContextHandle_t ctx = ThreadGeosContext();
  const double px = patch.center_x, py = patch.center_y;
  const double half = patch.size_m / 2.0;
  // get_patch_coord: the box about the centre, rotated by +angle about it.
  const Owned world_patch = Box(px - half, py - half, px + half, py + half, Rotation(patch.angle_deg, px, py));
  double wx0, wy0, wx1, wy1;
  Envelope(ctx, world_patch.g, &wx0, &wy0, &wx1, &wy1);
  // The local patch: get_patch_coord((0, 0, size, size)), rotated by 0.
  const Owned local_box = Box(0.0 - half, 0.0 - half, 0.0 + half, 0.0 + half, Rotation(0.0, 0.0, 0.0));
  const Affine to_local_rotation = Rotation(-patch.angle_deg, px, py);
  const Affine to_local_translation = Translation(-px, -py);
  const double trans = -0.0 + half;
  const double scale = patch.canvas_px / patch.size_m;
  const Affine to_canvas_translation = Translation(trans, trans);
  const Affine to_canvas_scale = Scale(scale, scale);
  for (const Geometry& g : geometries_) {
    // Disjoint envelopes: the intersection is empty and the devkit skips it.
    if (g.x_max < wx0 || g.x_min > wx1 || g.y_max < wy0 || g.y_min > wy1) continue;
    // GEOS may fail on an invalid polygon (drivable_area keeps them); the
    // devkit raises there, so no reference value exists: skipped, counted.
    Owned clipped(GEOSIntersection_r(ctx, g.geometry, world_patch.g));
    if (clipped.g == nullptr) {
      ++failed;
      continue;
    }
    if (GEOSisEmpty_r(ctx, clipped.g)) continue;
    Owned local = Transformed(Transformed(clipped.g, to_local_rotation).g, to_local_translation);
    if (polygons && GEOSGeomTypeId_r(ctx, local.g) == GEOS_POLYGON) {
      // _get_layer_polygon wraps a Polygon in a MultiPolygon.
      GEOSGeometry* part = local.release();
      local = Owned(GEOSGeom_createCollection_r(ctx, GEOS_MULTIPOLYGON, &part, 1));
    }
    Owned in_box(GEOSIntersection_r(ctx, local.g, local_box.g));
    if (in_box.g == nullptr) {
      ++failed;
      continue;
    }
    if (GEOSisEmpty_r(ctx, in_box.g)) continue;
    const Owned canvas = Transformed(Transformed(in_box.g, to_canvas_translation).g, to_canvas_scale);
    visit(ctx, canvas.g);
  }
  return failed;
}

int DevkitMapLayer::ForEachPolygon(const DevkitPatch& patch,
                                   const std::function<void(const CanvasPolygons&)>& visit) const {
  return Clip(patch, /*polygons=*/true, [&](GEOSContextHandle_t ctx, const GEOSGeometry* g) {
    CanvasPolygons polygons;
    CollectPolygons(ctx, g, &polygons);
    if (!polygons.exteriors.empty()) visit(polygons);
  });
}

int DevkitMapLayer::ForEachLinePart(const DevkitPatch& patch,
                                    const std::function<void(const std::vector<Point2>&)>& visit) const {
  return Clip(patch, /*polygons=*/false,
       [&](GEOSContextHandle_t ctx, const GEOSGeometry* g) { CollectLineParts(ctx, g, visit); });
}

}  // namespace bev::geom
