#include "synth/world.h"

#include <geos_c.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <queue>
#include <span>
#include <utility>

#include "core/check.h"
#include "synth/random.h"

namespace bev::synth {
namespace {

using geom::Point2;
using geom::Polygon2;
using geom::Ring;

// ---- A thin RAII layer over the reentrant GEOS C API. -----------------------

class Geos {
 public:
  Geos() : ctx_(GEOS_init_r()) { BEV_CHECK(ctx_ != nullptr); }
  ~Geos() { GEOS_finish_r(ctx_); }
  Geos(const Geos&) = delete;
  Geos& operator=(const Geos&) = delete;
  GEOSContextHandle_t ctx() const { return ctx_; }

 private:
  GEOSContextHandle_t ctx_;
};

struct GeomDeleter {
  GEOSContextHandle_t ctx;
  void operator()(GEOSGeometry* g) const { GEOSGeom_destroy_r(ctx, g); }
};
using GeomPtr = std::unique_ptr<GEOSGeometry, GeomDeleter>;

GeomPtr Own(const Geos& geos, GEOSGeometry* g) {
  BEV_CHECK(g != nullptr);
  return GeomPtr(g, GeomDeleter{geos.ctx()});
}

GEOSCoordSequence* MakeSeq(const Geos& geos, std::span<const Point2> points, bool close) {
  const unsigned n = static_cast<unsigned>(points.size() + (close ? 1 : 0));
  GEOSCoordSequence* seq = GEOSCoordSeq_create_r(geos.ctx(), n, 2);
  BEV_CHECK(seq != nullptr);
  for (unsigned i = 0; i < n; ++i) {
    const Point2& p = points[i % points.size()];
    GEOSCoordSeq_setXY_r(geos.ctx(), seq, i, p.x(), p.y());
  }
  return seq;
}

GeomPtr MakeLine(const Geos& geos, std::span<const Point2> points) {
  return Own(geos, GEOSGeom_createLineString_r(geos.ctx(), MakeSeq(geos, points, false)));
}

GeomPtr MakePolygon(const Geos& geos, const Polygon2& polygon) {
  GEOSGeometry* shell =
      GEOSGeom_createLinearRing_r(geos.ctx(), MakeSeq(geos, polygon.exterior, true));
  std::vector<GEOSGeometry*> holes;
  for (const Ring& hole : polygon.holes)
    holes.push_back(GEOSGeom_createLinearRing_r(geos.ctx(), MakeSeq(geos, hole, true)));
  return Own(geos, GEOSGeom_createPolygon_r(geos.ctx(), shell, holes.data(),
                                            static_cast<unsigned>(holes.size())));
}

GeomPtr MakeRect(const Geos& geos, double x0, double y0, double x1, double y1) {
  return MakePolygon(geos, Polygon2{{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, {}});
}

double SignedArea(const Ring& ring) {
  double twice = 0.0;
  for (std::size_t i = 0; i < ring.size(); ++i) {
    const Point2& a = ring[i];
    const Point2& b = ring[(i + 1) % ring.size()];
    twice += a.x() * b.y() - b.x() * a.y();
  }
  return 0.5 * twice;
}

Ring ReadRing(const Geos& geos, const GEOSGeometry* ring_geom, bool want_ccw) {
  const GEOSCoordSequence* seq = GEOSGeom_getCoordSeq_r(geos.ctx(), ring_geom);
  unsigned n = 0;
  GEOSCoordSeq_getSize_r(geos.ctx(), seq, &n);
  Ring ring;
  // GEOS repeats the first vertex at the end; Ring does not.
  for (unsigned i = 0; i + 1 < n; ++i) {
    double x = 0, y = 0;
    GEOSCoordSeq_getXY_r(geos.ctx(), seq, i, &x, &y);
    ring.emplace_back(x, y);
  }
  if ((SignedArea(ring) > 0) != want_ccw) std::reverse(ring.begin(), ring.end());
  return ring;
}

// Polygons of a Polygon / MultiPolygon / collection; exterior CCW, holes CW.
void AppendPolygons(const Geos& geos, const GEOSGeometry* g, std::vector<Polygon2>* out) {
  const int type = GEOSGeomTypeId_r(geos.ctx(), g);
  if (type == GEOS_POLYGON) {
    if (GEOSisEmpty_r(geos.ctx(), g)) return;
    Polygon2 polygon;
    polygon.exterior = ReadRing(geos, GEOSGetExteriorRing_r(geos.ctx(), g), true);
    const int holes = GEOSGetNumInteriorRings_r(geos.ctx(), g);
    for (int i = 0; i < holes; ++i)
      polygon.holes.push_back(ReadRing(geos, GEOSGetInteriorRingN_r(geos.ctx(), g, i), false));
    out->push_back(std::move(polygon));
  } else if (type == GEOS_MULTIPOLYGON || type == GEOS_GEOMETRYCOLLECTION) {
    const int n = GEOSGetNumGeometries_r(geos.ctx(), g);
    for (int i = 0; i < n; ++i) AppendPolygons(geos, GEOSGetGeometryN_r(geos.ctx(), g, i), out);
  }
}

std::vector<Polygon2> Polygons(const Geos& geos, const GEOSGeometry* g) {
  std::vector<Polygon2> out;
  AppendPolygons(geos, g, &out);
  return out;
}

GeomPtr UnionAll(const Geos& geos, std::vector<GeomPtr> parts) {
  std::vector<GEOSGeometry*> raw;
  for (GeomPtr& p : parts) raw.push_back(p.release());  // the collection takes ownership
  GeomPtr collection = Own(geos, GEOSGeom_createCollection_r(
                                     geos.ctx(), GEOS_GEOMETRYCOLLECTION, raw.data(),
                                     static_cast<unsigned>(raw.size())));
  return Own(geos, GEOSUnaryUnion_r(geos.ctx(), collection.get()));
}

GeomPtr Buffer(const Geos& geos, const GEOSGeometry* g, double distance_m, int cap, int join) {
  return Own(geos, GEOSBufferWithStyle_r(geos.ctx(), g, distance_m, 8, cap, join, 5.0));
}

GeomPtr Difference(const Geos& geos, const GEOSGeometry* a, const GEOSGeometry* b) {
  return Own(geos, GEOSDifference_r(geos.ctx(), a, b));
}

GeomPtr Intersection(const Geos& geos, const GEOSGeometry* a, const GEOSGeometry* b) {
  return Own(geos, GEOSIntersection_r(geos.ctx(), a, b));
}

// Line pieces of a LineString / MultiLineString / collection, contiguous
// pieces merged first.
void AppendLines(const Geos& geos, const GEOSGeometry* g, std::vector<std::vector<Point2>>* out) {
  const int type = GEOSGeomTypeId_r(geos.ctx(), g);
  if (type == GEOS_LINESTRING) {
    if (GEOSisEmpty_r(geos.ctx(), g)) return;
    const GEOSCoordSequence* seq = GEOSGeom_getCoordSeq_r(geos.ctx(), g);
    unsigned n = 0;
    GEOSCoordSeq_getSize_r(geos.ctx(), seq, &n);
    std::vector<Point2> line;
    for (unsigned i = 0; i < n; ++i) {
      double x = 0, y = 0;
      GEOSCoordSeq_getXY_r(geos.ctx(), seq, i, &x, &y);
      line.emplace_back(x, y);
    }
    out->push_back(std::move(line));
  } else if (type == GEOS_MULTILINESTRING || type == GEOS_GEOMETRYCOLLECTION) {
    const int n = GEOSGetNumGeometries_r(geos.ctx(), g);
    for (int i = 0; i < n; ++i) AppendLines(geos, GEOSGetGeometryN_r(geos.ctx(), g, i), out);
  }
}

std::vector<std::vector<Point2>> Lines(const Geos& geos, const GEOSGeometry* g) {
  std::vector<std::vector<Point2>> out;
  if (GEOSGeomTypeId_r(geos.ctx(), g) == GEOS_MULTILINESTRING) {
    const GeomPtr merged = Own(geos, GEOSLineMerge_r(geos.ctx(), g));
    AppendLines(geos, merged.get(), &out);
  } else {
    AppendLines(geos, g, &out);
  }
  return out;
}

// The polyline moved width_m to its left (negative: right), each vertex along
// the bisector of its edges' normals (the curved road's 1-degree steps make
// the miter correction negligible).
std::vector<Point2> OffsetPolyline(std::span<const Point2> line, double width_m) {
  std::vector<Point2> out;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const Point2 d = (line[std::min(i + 1, line.size() - 1)] - line[i > 0 ? i - 1 : 0]).normalized();
    out.push_back(line[i] + width_m * Point2(-d.y(), d.x()));
  }
  return out;
}

// The band between a polyline and its offset by width_m (left when > 0).
GeomPtr Band(const Geos& geos, std::span<const Point2> line, double width_m) {
  Ring ring(line.begin(), line.end());
  const std::vector<Point2> offset = OffsetPolyline(line, width_m);
  ring.insert(ring.end(), offset.rbegin(), offset.rend());
  if (SignedArea(ring) < 0) std::reverse(ring.begin(), ring.end());
  return MakePolygon(geos, Polygon2{std::move(ring), {}});
}

bool ContainsPoint(const Geos& geos, const Polygon2& polygon, const Point2& p) {
  const GeomPtr g = MakePolygon(geos, polygon);
  const GeomPtr point = Own(geos, GEOSGeom_createPointFromXY_r(geos.ctx(), p.x(), p.y()));
  return GEOSIntersects_r(geos.ctx(), g.get(), point.get()) == 1;
}

Point2 Centroid(const Ring& ring) {
  Point2 sum = Point2::Zero();
  for (const Point2& p : ring) sum += p;
  return sum / static_cast<double>(ring.size());
}

// A feature built by GEOS: valid by construction, asserted because a wrong
// `valid` flag would silently corrupt every test that trusts it.
void AddValid(const Geos& geos, MapLayer layer, std::vector<Polygon2> polygons,
              std::vector<MapFeature>* features) {
  for (Polygon2& polygon : polygons) {
    GeomPtr g = MakePolygon(geos, polygon);
    BEV_CHECK(GEOSisValid_r(geos.ctx(), g.get()) == 1);
    features->push_back(MapFeature{layer, std::move(polygon), true});
  }
}

// A self-intersecting quadrilateral ("bow-tie") centred at `c`.
Polygon2 BowTie(const Point2& c, double half_m) {
  return Polygon2{{c + Point2(-half_m, -half_m), c + Point2(half_m, half_m),
                   c + Point2(half_m, -half_m), c + Point2(-half_m, half_m)},
                  {}};
}

Ring RectRing(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

double Heading(const Point2& d) { return std::atan2(d.y(), d.x()); }

void AddPolygonChecked(const Geos& geos, const Polygon2& polygon) {
  const GeomPtr g = MakePolygon(geos, polygon);
  BEV_CHECK(GEOSisValid_r(geos.ctx(), g.get()) == 1);
}

// Pieces of g worth a map record: GEOS overlays leave slivers along shared edges.
std::vector<Polygon2> Pieces(const Geos& geos, const GEOSGeometry* g, double min_area_m2) {
  std::vector<Polygon2> out;
  for (Polygon2& p : Polygons(geos, g)) {
    const GeomPtr pg = MakePolygon(geos, p);
    double area = 0;
    GEOSArea_r(geos.ctx(), pg.get(), &area);
    if (area < min_area_m2 || GEOSisValid_r(geos.ctx(), pg.get()) != 1) continue;
    out.push_back(std::move(p));
  }
  return out;
}

// Bounding box of a geometry: xmin, ymin, xmax, ymax.
std::array<double, 4> Envelope(const Geos& geos, const GEOSGeometry* g) {
  std::array<double, 4> e{};
  GEOSGeom_getXMin_r(geos.ctx(), g, &e[0]);
  GEOSGeom_getYMin_r(geos.ctx(), g, &e[1]);
  GEOSGeom_getXMax_r(geos.ctx(), g, &e[2]);
  GEOSGeom_getYMax_r(geos.ctx(), g, &e[3]);
  return e;
}

bool EnvelopesMeet(const std::array<double, 4>& a, const std::array<double, 4>& b) {
  return a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3];
}

// Index of the first geometry holding p, or -1.
int IndexContaining(const Geos& geos, const std::vector<GeomPtr>& geoms, const Point2& p) {
  const GeomPtr point = Own(geos, GEOSGeom_createPointFromXY_r(geos.ctx(), p.x(), p.y()));
  for (std::size_t i = 0; i < geoms.size(); ++i)
    if (GEOSIntersects_r(geos.ctx(), geoms[i].get(), point.get()) == 1) return static_cast<int>(i);
  return -1;
}

// World::road_map from the road centrelines and the drivable area (see RoadMap).
void BuildRoadMap(const Geos& geos, const WorldOptions& options, const GEOSGeometry* drivable,
                  const std::vector<Polygon2>& crossings,
                  const std::vector<std::pair<int, int>>& crossing_arms, World* world) {
  RoadMap& map = world->road_map;
  const double half_road = 0.5 * options.road_width_m;
  const double lane_w = map.lane_width_m;
  // Intersections reach to where the crossings start, fillets included.
  const double junction_half = half_road + options.kerb_radius_m + 0.5;
  std::vector<GeomPtr> taken;  // every segment so far, to keep them disjoint
  std::vector<std::array<double, 4>> taken_envelopes;
  // Rectangle clips first: overlays on the whole drivable area cost its size each time.
  auto clip = [&](const GEOSGeometry* big, const GEOSGeometry* near) {
    const std::array<double, 4> e = Envelope(geos, near);
    return Own(geos, GEOSClipByRect_r(geos.ctx(), big, e[0] - 1, e[1] - 1, e[2] + 1, e[3] + 1));
  };
  auto add_segments = [&](const GEOSGeometry* region, bool is_intersection) {
    std::vector<int> added;
    GeomPtr rest = Intersection(geos, clip(drivable, region).get(), region);
    if (GEOSisEmpty_r(geos.ctx(), rest.get())) return added;
    const std::array<double, 4> envelope = Envelope(geos, rest.get());
    std::vector<GeomPtr> nearby;
    for (std::size_t i = 0; i < taken.size(); ++i)
      if (EnvelopesMeet(envelope, taken_envelopes[i]))
        nearby.push_back(Own(geos, GEOSGeom_clone_r(geos.ctx(), taken[i].get())));
    if (!nearby.empty()) rest = Difference(geos, rest.get(), UnionAll(geos, std::move(nearby)).get());
    for (Polygon2& piece : Pieces(geos, rest.get(), 1.0)) {
      taken.push_back(MakePolygon(geos, piece));
      taken_envelopes.push_back(Envelope(geos, taken.back().get()));
      added.push_back(static_cast<int>(map.segments.size()));
      map.segments.push_back(RoadSegment{std::move(piece), is_intersection});
    }
    return added;
  };
  for (const Point2& j : world->junctions) {
    const GeomPtr square = MakeRect(geos, j.x() - junction_half, j.y() - junction_half,
                                    j.x() + junction_half, j.y() + junction_half);
    add_segments(square.get(), true);
  }
  // Where the curved road (the last road) crosses or meets a grid road.
  const Road& arc = world->roads.back();
  const std::size_t num_grid_roads = world->roads.size() - 1;
  {
    const GeomPtr arc_zone = Buffer(geos, MakeLine(geos, arc.centerline_m).get(), junction_half,
                                    GEOSBUF_CAP_FLAT, GEOSBUF_JOIN_ROUND);
    for (std::size_t r = 0; r < num_grid_roads; ++r) {
      const GeomPtr zone = Buffer(geos, MakeLine(geos, world->roads[r].centerline_m).get(),
                                  junction_half, GEOSBUF_CAP_FLAT, GEOSBUF_JOIN_MITRE);
      const GeomPtr both = Intersection(geos, zone.get(), arc_zone.get());
      if (!GEOSisEmpty_r(geos.ctx(), both.get())) add_segments(both.get(), true);
    }
  }
  // Dividers stop 1.5 m short of each crossing (and so of its stop line).
  std::vector<GeomPtr> crossing_geoms;
  for (const Polygon2& c : crossings) crossing_geoms.push_back(MakePolygon(geos, c));
  const GeomPtr crossing_zone =
      Buffer(geos, UnionAll(geos, std::move(crossing_geoms)).get(), 1.5, GEOSBUF_CAP_ROUND,
             GEOSBUF_JOIN_MITRE);
  auto add_dividers = [&](std::vector<Divider>* out, const std::vector<Point2>& line,
                          const GEOSGeometry* where, int segment_index) {
    const GeomPtr clipped = Intersection(geos, MakeLine(geos, line).get(), where);
    for (std::vector<Point2>& piece : Lines(geos, clipped.get())) {
      double length = 0;
      for (std::size_t i = 1; i < piece.size(); ++i) length += (piece[i] - piece[i - 1]).norm();
      if (length >= 1.0) out->push_back(Divider{std::move(piece), segment_index});
    }
  };
  // Stretches between intersections: blocks per side, lanes, dividers.
  const double far = half_road + 2.0;
  for (std::size_t r = 0; r <= num_grid_roads; ++r) {
    const std::vector<Point2>& centre = world->roads[r].centerline_m;
    const GeomPtr strip = Buffer(geos, MakeLine(geos, centre).get(), far, GEOSBUF_CAP_FLAT,
                                 r < num_grid_roads ? GEOSBUF_JOIN_MITRE : GEOSBUF_JOIN_ROUND);
    for (const int s : add_segments(strip.get(), false)) {
      const GeomPtr segment = MakePolygon(geos, map.segments[s].polygon);
      const GeomPtr divider_area =
          Difference(geos, segment.get(), clip(crossing_zone.get(), segment.get()).get());
      for (const double side : {1.0, -1.0}) {
        const int first_block = static_cast<int>(map.blocks.size());
        std::vector<GeomPtr> side_blocks;
        for (Polygon2& block : Pieces(
                 geos, Intersection(geos, segment.get(), Band(geos, centre, side * far).get()).get(), 1.0)) {
          side_blocks.push_back(MakePolygon(geos, block));
          map.blocks.push_back(RoadBlock{std::move(block), s});
        }
        for (Polygon2& lane : Pieces(
                 geos, Intersection(geos, segment.get(), Band(geos, centre, side * lane_w).get()).get(), 1.0)) {
          const GeomPtr lane_geom = MakePolygon(geos, lane);
          const GeomPtr inside = Own(geos, GEOSPointOnSurface_r(geos.ctx(), lane_geom.get()));
          double x = 0, y = 0;
          GEOSGeomGetX_r(geos.ctx(), inside.get(), &x);
          GEOSGeomGetY_r(geos.ctx(), inside.get(), &y);
          const int b = IndexContaining(geos, side_blocks, {x, y});
          map.lanes.push_back(Lane{std::move(lane), s, b < 0 ? first_block : first_block + b});
        }
        add_dividers(&map.lane_dividers, OffsetPolyline(centre, side * lane_w), divider_area.get(), s);
      }
      add_dividers(&map.road_dividers, centre, divider_area.get(), s);
    }
  }
  // Whatever the closing added beyond the strips and zones (small fillets).
  {
    const GeomPtr everything = MakeRect(geos, -1e7, -1e7, 1e7, 1e7);
    add_segments(everything.get(), true);
  }
  for (RoadSegment& s : map.segments) {
    AddPolygonChecked(geos, s.polygon);
    const GeomPtr g = MakePolygon(geos, s.polygon);
    const GeomPtr inside = Own(geos, GEOSPointOnSurface_r(geos.ctx(), g.get()));
    double x = 0, y = 0;
    GEOSGeomGetX_r(geos.ctx(), inside.get(), &x);
    GEOSGeomGetY_r(geos.ctx(), inside.get(), &y);
    for (std::size_t i = 0; i < world->features.size() && s.drivable_feature < 0; ++i) {
      const MapFeature& f = world->features[i];
      if (f.layer == MapLayer::kDrivableArea && f.valid && ContainsPoint(geos, f.polygon, {x, y}))
        s.drivable_feature = static_cast<int>(i);
    }
  }

  // Stop lines across each inbound driving lane, 0.5 m before its crossing.
  std::vector<GeomPtr> segment_geoms, block_geoms;
  for (const RoadSegment& s : map.segments) segment_geoms.push_back(MakePolygon(geos, s.polygon));
  for (const RoadBlock& b : map.blocks) block_geoms.push_back(MakePolygon(geos, b.polygon));
  const double side = options.drive_on_left ? -1.0 : 1.0;
  for (std::size_t k = 0; k < crossings.size(); ++k) {
    map.crossing_segment.push_back(IndexContaining(geos, segment_geoms, Centroid(crossings[k].exterior)));
    const auto [a, b] = crossing_arms[k];
    const Point2 p = world->junctions[a];
    const Point2 d = (world->junctions[b] - p).normalized();
    const Point2 n = side * Point2(-d.y(), d.x());  // towards the inbound lane
    const double s0 = junction_half + 3.0 + 0.5, s1 = s0 + 0.6;
    Ring ring = {p + d * s0 + n * 0.2, p + d * s1 + n * 0.2, p + d * s1 + n * (lane_w - 0.2),
                 p + d * s0 + n * (lane_w - 0.2)};
    if (SignedArea(ring) < 0) std::reverse(ring.begin(), ring.end());
    const GeomPtr rect = MakePolygon(geos, Polygon2{ring, {}});
    std::vector<Polygon2> pieces = Pieces(geos, Intersection(geos, rect.get(), drivable).get(), 0.5);
    if (pieces.empty()) continue;
    const int degree = static_cast<int>(world->neighbors[a].size());
    StopLine stop;
    stop.type = degree >= 4 ? StopLineType::kTrafficLight
                : degree == 3 ? StopLineType::kPedCrossing
                              : StopLineType::kStopSign;
    stop.crossing = stop.type == StopLineType::kPedCrossing ? static_cast<int>(k) : -1;
    stop.polygon = std::move(pieces.front());
    stop.block = IndexContaining(geos, block_geoms, Centroid(stop.polygon.exterior));
    map.stop_lines.push_back(std::move(stop));
  }
}

}  // namespace

WorldOptions LocationOptions(std::string_view location) {
  WorldOptions options;
  options.location = std::string(location);
  if (location == "singapore-onenorth") {
    options.origin_m = {220.0, 480.0};
    options.blocks_x = 6;
    options.blocks_y = 7;
    options.block_pitch_m = 105.0;
    options.drive_on_left = true;
  } else if (location == "MIA") {
    options.origin_m = {-1400.0, 250.0};  // Argoverse city frames have large offsets
    options.block_pitch_m = 120.0;
  } else if (location == "PIT") {
    options.origin_m = {1200.0, -300.0};
    options.blocks_x = 7;
    options.block_pitch_m = 100.0;
  }
  return options;
}

std::string_view StopLineTypeName(StopLineType type) {
  switch (type) {
    case StopLineType::kPedCrossing: return "PED_CROSSING";
    case StopLineType::kTrafficLight: return "TRAFFIC_LIGHT";
    case StopLineType::kStopSign: return "STOP_SIGN";
  }
  return "";
}

std::string_view MapLayerName(MapLayer layer) {
  switch (layer) {
    case MapLayer::kDrivableArea: return "drivable_area";
    case MapLayer::kPedCrossing: return "ped_crossing";
    case MapLayer::kWalkway: return "walkway";
    case MapLayer::kCarpark: return "carpark_area";
  }
  return "";
}

World BuildWorld(const WorldOptions& options, std::uint64_t seed) {
  BEV_CHECK(options.blocks_x >= 3 && options.blocks_y >= 3);
  Geos geos;
  Rng rng(SubSeed(seed, "world:" + options.location));
  World world;
  world.options = options;
  const int nx = options.blocks_x + 1;  // junctions per row
  const int ny = options.blocks_y + 1;
  const double pitch = options.block_pitch_m;
  const double half_road = 0.5 * options.road_width_m;
  auto node_id = [nx](int i, int j) { return j * nx + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) world.junctions.push_back(options.origin_m + Point2(i, j) * pitch);
  world.neighbors.assign(world.junctions.size(), {});
  auto link = [&](int a, int b) {
    world.neighbors[a].push_back(b);
    world.neighbors[b].push_back(a);
  };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      if (i + 1 < nx) link(node_id(i, j), node_id(i + 1, j));
      if (j + 1 < ny) link(node_id(i, j), node_id(i, j + 1));
    }
  // Drop some interior roads: their junctions become T junctions and their
  // blocks merge into L / T / rectangular super-blocks (non-convex holes).
  auto degree = [&](int a) { return static_cast<int>(world.neighbors[a].size()); };
  auto unlink = [&](int a, int b) {
    std::erase(world.neighbors[a], b);
    std::erase(world.neighbors[b], a);
  };
  for (int j = 1; j + 1 < ny; ++j)
    for (int i = 1; i + 1 < nx; ++i) {
      const int a = node_id(i, j);
      for (const int b : {node_id(i + 1, j), node_id(i, j + 1)}) {
        const bool b_interior = (b % nx) + 1 < nx && (b / nx) + 1 < ny;
        if (b_interior && degree(a) == 4 && degree(b) == 4 && rng.Chance(0.18)) unlink(a, b);
      }
    }
  for (auto& list : world.neighbors) std::sort(list.begin(), list.end());
  {  // every junction must stay reachable for routing
    std::vector<bool> seen(world.junctions.size(), false);
    std::queue<int> todo;
    todo.push(0);
    seen[0] = true;
    while (!todo.empty()) {
      const int a = todo.front();
      todo.pop();
      for (const int b : world.neighbors[a])
        if (!seen[b]) seen[b] = true, todo.push(b);
    }
    BEV_CHECK(std::all_of(seen.begin(), seen.end(), [](bool s) { return s; }));
  }
  for (int a = 0; a < static_cast<int>(world.junctions.size()); ++a)
    for (const int b : world.neighbors[a])
      if (a < b) world.roads.push_back(Road{{world.junctions[a], world.junctions[b]},
                                            options.road_width_m});
  // One curved road across the blocks: a quarter circle about the grid's
  // south-west corner, ending on the south and west boundary roads.
  {
    Road arc{{}, options.road_width_m};
    const double radius = 2.5 * pitch;
    for (int k = 0; k <= 90; ++k) {
      const double angle = k * std::numbers::pi / 180.0;
      arc.centerline_m.push_back(options.origin_m +
                                 radius * Point2(std::cos(angle), std::sin(angle)));
    }
    world.roads.push_back(std::move(arc));
  }

  // Drivable area: union of the road strips, concave corners filleted by a
  // morphological closing (kerb radius), median islands cut out as holes.
  std::vector<GeomPtr> strips;
  for (const Road& road : world.roads)
    strips.push_back(Buffer(geos, MakeLine(geos, road.centerline_m).get(), 0.5 * road.width_m,
                            GEOSBUF_CAP_SQUARE, GEOSBUF_JOIN_MITRE));
  const GeomPtr roads_union = UnionAll(geos, std::move(strips));
  const GeomPtr grown = Buffer(geos, roads_union.get(), options.kerb_radius_m,
                               GEOSBUF_CAP_ROUND, GEOSBUF_JOIN_ROUND);
  const GeomPtr drivable = Buffer(geos, grown.get(), -options.kerb_radius_m, GEOSBUF_CAP_ROUND,
                                  GEOSBUF_JOIN_ROUND);
  std::vector<GeomPtr> islands;
  for (int a = 0; a < static_cast<int>(world.junctions.size()); ++a)
    for (const int b : world.neighbors[a]) {
      if (a > b || !rng.Chance(0.3)) continue;
      const Point2 mid = 0.5 * (world.junctions[a] + world.junctions[b]);
      const bool along_x = std::abs(world.junctions[a].y() - world.junctions[b].y()) < 1e-9;
      const double half_len = 14.0, half_width = 0.6;
      islands.push_back(along_x ? MakeRect(geos, mid.x() - half_len, mid.y() - half_width,
                                           mid.x() + half_len, mid.y() + half_width)
                                : MakeRect(geos, mid.x() - half_width, mid.y() - half_len,
                                           mid.x() + half_width, mid.y() + half_len));
    }
  const GeomPtr islands_union = UnionAll(geos, std::move(islands));
  const GeomPtr drivable_islands = Difference(geos, drivable.get(), islands_union.get());
  // Split into 2 x 2 tiles along block-centre lines, like the several polygons
  // of a real drivable_area record.
  const Point2 grid_max = options.origin_m + Point2(options.blocks_x, options.blocks_y) * pitch;
  const double margin = options.road_width_m + 10.0;
  const double cut_x = options.origin_m.x() + (options.blocks_x / 2 + 0.5) * pitch;
  const double cut_y = options.origin_m.y() + (options.blocks_y / 2 + 0.5) * pitch;
  const std::array<double, 3> xs = {options.origin_m.x() - margin, cut_x, grid_max.x() + margin};
  const std::array<double, 3> ys = {options.origin_m.y() - margin, cut_y, grid_max.y() + margin};
  for (int tj = 0; tj < 2; ++tj)
    for (int ti = 0; ti < 2; ++ti) {
      const GeomPtr tile = MakeRect(geos, xs[ti], ys[tj], xs[ti + 1], ys[tj + 1]);
      AddValid(geos, MapLayer::kDrivableArea,
               Polygons(geos, Intersection(geos, drivable_islands.get(), tile.get()).get()),
               &world.features);
    }
  // Interior positions of blocks that hold neither buildings nor car parks get
  // the invalid bow-ties, so a reader that keeps them paints visible garbage.
  auto block_center = [&](int bi, int bj) -> Point2 {
    return options.origin_m + Point2(bi + 0.5, bj + 0.5) * pitch;
  };
  world.features.push_back(
      MapFeature{MapLayer::kDrivableArea, BowTie(block_center(1, 0), 10.0), false});

  // Ped crossings: a 3 m band across every road arm of every junction, just
  // beyond the kerb fillet.
  std::vector<Polygon2> crossings;
  std::vector<std::pair<int, int>> crossing_arms;  // (junction, neighbour) of each
  for (int a = 0; a < static_cast<int>(world.junctions.size()); ++a)
    for (const int b : world.neighbors[a]) {
      crossing_arms.emplace_back(a, b);
      const Point2 p = world.junctions[a];
      const Point2 d = (world.junctions[b] - p).normalized();
      const Point2 n(-d.y(), d.x());
      const double s0 = half_road + options.kerb_radius_m + 0.5, s1 = s0 + 3.0;
      Ring ring = {p + d * s0 - n * half_road, p + d * s1 - n * half_road,
                   p + d * s1 + n * half_road, p + d * s0 + n * half_road};
      if (SignedArea(ring) < 0) std::reverse(ring.begin(), ring.end());
      crossings.push_back(Polygon2{std::move(ring), {}});
    }
  BuildRoadMap(geos, options, drivable_islands.get(), crossings, crossing_arms, &world);
  AddValid(geos, MapLayer::kPedCrossing, std::move(crossings), &world.features);
  world.features.push_back(
      MapFeature{MapLayer::kPedCrossing, BowTie(block_center(2, 1), 6.0), false});

  // Walkways: the strip of walkway_width_m outside the (pre-island) drivable area.
  const GeomPtr walk_outer =
      Buffer(geos, drivable.get(), options.walkway_width_m, GEOSBUF_CAP_ROUND, GEOSBUF_JOIN_MITRE);
  AddValid(geos, MapLayer::kWalkway,
           Polygons(geos, Difference(geos, walk_outer.get(), drivable.get()).get()),
           &world.features);
  world.features.push_back(
      MapFeature{MapLayer::kWalkway, BowTie(block_center(0, 2), 8.0), false});

  // Blocks: car parks (L-shaped) or lots of buildings, kept clear of every road
  // and walkway (the curved road crosses some blocks).
  const double inset = half_road + options.walkway_width_m + 1.5;
  const GeomPtr keep_out = Buffer(geos, roads_union.get(), options.walkway_width_m + 1.5,
                                  GEOSBUF_CAP_ROUND, GEOSBUF_JOIN_MITRE);
  std::vector<Polygon2> carparks;
  for (int bj = 0; bj < options.blocks_y; ++bj)
    for (int bi = 0; bi < options.blocks_x; ++bi) {
      const bool bow_tie_block = (bi == 1 && bj == 0) || (bi == 2 && bj == 1) ||
                                 (bi == 0 && bj == 2) || (bi == 3 && bj == 2);
      if (bow_tie_block) continue;
      const double x0 = options.origin_m.x() + bi * pitch + inset;
      const double y0 = options.origin_m.y() + bj * pitch + inset;
      const double x1 = options.origin_m.x() + (bi + 1) * pitch - inset;
      const double y1 = options.origin_m.y() + (bj + 1) * pitch - inset;
      if (rng.Chance(0.17)) {
        // L shape: the block interior minus one corner quadrant.
        const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
        const int corner = rng.Below(4);
        const GeomPtr full = MakeRect(geos, x0, y0, x1, y1);
        const GeomPtr notch = MakeRect(geos, corner & 1 ? cx : x0 - 1, corner & 2 ? cy : y0 - 1,
                                       corner & 1 ? x1 + 1 : cx, corner & 2 ? y1 + 1 : cy);
        const GeomPtr l_shape = Difference(geos, full.get(), notch.get());
        for (Polygon2& part : Polygons(geos, Difference(geos, l_shape.get(), keep_out.get()).get()))
          if (std::abs(SignedArea(part.exterior)) > 200.0) carparks.push_back(std::move(part));
        continue;
      }
      // 2 x 2 lots separated by 4 m; a few empty, a few L-shaped footprints.
      const double lot_w = 0.5 * (x1 - x0 - 4.0), lot_h = 0.5 * (y1 - y0 - 4.0);
      for (int lj = 0; lj < 2; ++lj)
        for (int li = 0; li < 2; ++li) {
          if (rng.Chance(0.12)) continue;
          const double lx0 = x0 + li * (lot_w + 4.0) + rng.Uniform(0.0, 5.0);
          const double ly0 = y0 + lj * (lot_h + 4.0) + rng.Uniform(0.0, 5.0);
          const double lx1 = x0 + li * (lot_w + 4.0) + lot_w - rng.Uniform(0.0, 5.0);
          const double ly1 = y0 + lj * (lot_h + 4.0) + lot_h - rng.Uniform(0.0, 5.0);
          Building building{RectRing(lx0, ly0, lx1, ly1), rng.Uniform(5.0, 40.0)};
          if (rng.Chance(0.2)) {
            // Cut the lot's outer-right-top corner: an L (non-convex) footprint.
            const double mx = 0.5 * (lx0 + lx1), my = 0.5 * (ly0 + ly1);
            building.footprint = {{lx0, ly0}, {lx1, ly0}, {lx1, my}, {mx, my}, {mx, ly1}, {lx0, ly1}};
          }
          const GeomPtr footprint = MakePolygon(geos, Polygon2{building.footprint, {}});
          if (GEOSIntersects_r(geos.ctx(), footprint.get(), keep_out.get()) != 0) continue;
          world.buildings.push_back(std::move(building));
        }
    }
  AddValid(geos, MapLayer::kCarpark, std::move(carparks), &world.features);
  world.features.push_back(
      MapFeature{MapLayer::kCarpark, BowTie(block_center(3, 2), 12.0), false});

  {
    auto layer_union = [&](MapLayer layer) {
      std::vector<GeomPtr> parts;
      for (const MapFeature& f : world.features)
        if (f.layer == layer && f.valid) parts.push_back(MakePolygon(geos, f.polygon));
      return parts.empty() ? std::vector<Polygon2>{} : Polygons(geos, UnionAll(geos, std::move(parts)).get());
    };
    world.placement.drivable = layer_union(MapLayer::kDrivableArea);
    world.placement.walkway = layer_union(MapLayer::kWalkway);
    world.placement.carpark = layer_union(MapLayer::kCarpark);
    std::vector<GeomPtr> keep_out;
    for (const RoadSegment& s : world.road_map.segments)
      if (s.is_intersection) keep_out.push_back(MakePolygon(geos, s.polygon));
    for (const MapFeature& f : world.features)
      if (f.layer == MapLayer::kPedCrossing && f.valid)
        keep_out.push_back(Buffer(geos, MakePolygon(geos, f.polygon).get(), 1.0, GEOSBUF_CAP_ROUND,
                                  GEOSBUF_JOIN_MITRE));
    world.placement.keep_out = Polygons(geos, UnionAll(geos, std::move(keep_out)).get());
  }
  world.min_m = Point2::Constant(1e300);
  world.max_m = Point2::Constant(-1e300);
  for (const MapFeature& f : world.features)
    for (const Point2& p : f.polygon.exterior) {
      world.min_m = world.min_m.cwiseMin(p);
      world.max_m = world.max_m.cwiseMax(p);
    }
  return world;
}

// ---- Ego path. ---------------------------------------------------------------

geom::Rigid3 ToRigid3(const Pose2& pose) {
  geom::Rigid3 t = geom::Rigid3::Identity();
  t.linear() = Eigen::AngleAxisd(pose.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(pose.x_m, pose.y_m, 0.0);
  return t;
}

EgoPath PlanEgoPath(const World& world, const EgoPathOptions& options, std::uint64_t seed) {
  const int n = static_cast<int>(world.junctions.size());
  const double pitch = world.options.block_pitch_m;
  std::vector<int> route;
  for (int attempt = 0; attempt < 200 && route.empty(); ++attempt) {
    Rng rng(SubSeed(seed, "ego_path", attempt));
    std::vector<int> nodes = {rng.Below(n)};
    std::vector<std::pair<int, int>> used;
    double length = 0.0;
    while (length < options.min_length_m + 2 * pitch) {
      const int at = nodes.back();
      std::vector<int> options_next;
      for (const int b : world.neighbors[at]) {
        const std::pair<int, int> edge = std::minmax(at, b);
        if (nodes.size() >= 2 && b == nodes[nodes.size() - 2]) continue;
        if (std::find(used.begin(), used.end(), edge) != used.end()) continue;
        options_next.push_back(b);
      }
      if (options_next.empty()) break;
      int next = options_next[rng.Below(static_cast<int>(options_next.size()))];
      if (nodes.size() >= 2 && rng.Chance(0.5)) {  // prefer going straight on
        const Point2 d_in = world.junctions[at] - world.junctions[nodes[nodes.size() - 2]];
        for (const int b : options_next)
          if ((world.junctions[b] - world.junctions[at]).normalized().dot(d_in.normalized()) > 0.99)
            next = b;
      }
      used.push_back(std::minmax(at, next));
      nodes.push_back(next);
      length += (world.junctions[next] - world.junctions[at]).norm();
    }
    if (length >= options.min_length_m + 2 * pitch) route = std::move(nodes);
  }
  BEV_CHECK(!route.empty());

  EgoPath path;
  path.speed_mps = options.speed_mps;
  path.route = route;
  const double side = world.options.drive_on_left ? -1.0 : 1.0;
  auto offset = [&](const Point2& d) -> Point2 { return options.lane_offset_m * side * Point2(d.y(), -d.x()); };
  auto dir = [&](int k) -> Point2 {
    return (world.junctions[route[k + 1]] - world.junctions[route[k]]).normalized().eval();
  };
  auto add_straight = [&](const Point2& from, const Point2& to) {
    const double len = (to - from).norm();
    if (len > 1e-9) path.segments.push_back(PathSegment{from, Heading(to - from), len, 0.0});
  };
  Point2 at = world.junctions[route[0]] + offset(dir(0));
  const double r = options.turn_radius_m;
  for (std::size_t k = 1; k + 1 < route.size(); ++k) {
    const Point2 a = dir(k - 1), b = dir(k);
    if (a.dot(b) > 0.99) continue;  // straight through the junction
    const Point2 corner = world.junctions[route[k]] + offset(a) + offset(b);
    add_straight(at, corner - r * a);
    const double turn = a.x() * b.y() - a.y() * b.x() > 0 ? 1.0 : -1.0;  // left = +
    path.segments.push_back(
        PathSegment{corner - r * a, Heading(a), r * std::numbers::pi / 2, turn / r});
    at = corner + r * b;
  }
  add_straight(at, world.junctions[route.back()] + offset(dir(route.size() - 2)));
  double s = 0.0;
  for (const PathSegment& seg : path.segments) {
    path.segment_start_m.push_back(s);
    s += seg.length_m;
  }
  path.length_m = s;
  return path;
}

Pose2 PoseAtDistance(const EgoPath& path, double s_m) {
  BEV_CHECK(!path.segments.empty());
  s_m = std::clamp(s_m, 0.0, path.length_m);
  const auto it = std::upper_bound(path.segment_start_m.begin(), path.segment_start_m.end(), s_m);
  const std::size_t i = static_cast<std::size_t>(std::max<std::ptrdiff_t>(
      0, std::distance(path.segment_start_m.begin(), it) - 1));
  const PathSegment& seg = path.segments[i];
  const double u = std::min(s_m - path.segment_start_m[i], seg.length_m);
  const double h0 = seg.start_heading_rad;
  const double k = seg.curvature_per_m;
  Pose2 pose;
  if (k == 0.0) {
    pose.x_m = seg.start.x() + u * std::cos(h0);
    pose.y_m = seg.start.y() + u * std::sin(h0);
  } else {  // exact circular arc
    pose.x_m = seg.start.x() + (std::sin(h0 + k * u) - std::sin(h0)) / k;
    pose.y_m = seg.start.y() - (std::cos(h0 + k * u) - std::cos(h0)) / k;
  }
  pose.yaw_rad = std::remainder(h0 + k * u, 2 * std::numbers::pi);
  return pose;
}

// ---- Objects. ----------------------------------------------------------------

namespace {

constexpr std::array<ObjectKind, kNumObjectKinds> kAllKinds = {
    ObjectKind::kCar, ObjectKind::kTruck, ObjectKind::kBusRigid, ObjectKind::kBusBendy,
    ObjectKind::kTrailer, ObjectKind::kConstructionVehicle, ObjectKind::kPedestrianAdult,
    ObjectKind::kPedestrianChild, ObjectKind::kConstructionWorker, ObjectKind::kPoliceOfficer,
    ObjectKind::kMotorcycle, ObjectKind::kBicycle, ObjectKind::kTrafficCone, ObjectKind::kBarrier,
    ObjectKind::kAnimal, ObjectKind::kDebris, ObjectKind::kPushablePullable,
    ObjectKind::kBicycleRack, ObjectKind::kPoliceCar, ObjectKind::kAmbulance,
    ObjectKind::kStroller, ObjectKind::kWheelchair, ObjectKind::kPersonalMobility,
    ObjectKind::kBicyclist, ObjectKind::kMotorcyclist, ObjectKind::kMoped,
    ObjectKind::kOtherMover, ObjectKind::kOnRoadObstacle};

struct KindInfo {
  std::string_view nuscenes;
  std::string_view argoverse;
  double length_m, width_m, height_m;
};

KindInfo Info(ObjectKind kind) {
  switch (kind) {
    case ObjectKind::kCar: return {"vehicle.car", "VEHICLE", 4.6, 1.9, 1.6};
    case ObjectKind::kTruck: return {"vehicle.truck", "LARGE_VEHICLE", 7.5, 2.5, 3.2};
    case ObjectKind::kBusRigid: return {"vehicle.bus.rigid", "BUS", 11.5, 2.9, 3.4};
    case ObjectKind::kBusBendy: return {"vehicle.bus.bendy", "BUS", 18.0, 2.9, 3.3};
    case ObjectKind::kTrailer: return {"vehicle.trailer", "TRAILER", 9.0, 2.5, 3.6};
    case ObjectKind::kConstructionVehicle:
      return {"vehicle.construction", "LARGE_VEHICLE", 6.5, 2.8, 3.1};
    case ObjectKind::kPedestrianAdult: return {"human.pedestrian.adult", "PEDESTRIAN", 0.7, 0.65, 1.75};
    case ObjectKind::kPedestrianChild: return {"human.pedestrian.child", "PEDESTRIAN", 0.5, 0.5, 1.2};
    case ObjectKind::kConstructionWorker:
      return {"human.pedestrian.construction_worker", "PEDESTRIAN", 0.75, 0.7, 1.8};
    case ObjectKind::kPoliceOfficer:
      return {"human.pedestrian.police_officer", "PEDESTRIAN", 0.7, 0.7, 1.8};
    case ObjectKind::kMotorcycle: return {"vehicle.motorcycle", "MOTORCYCLE", 2.1, 0.8, 1.4};
    case ObjectKind::kBicycle: return {"vehicle.bicycle", "BICYCLE", 1.8, 0.6, 1.2};
    case ObjectKind::kTrafficCone:
      return {"movable_object.trafficcone", "ON_ROAD_OBSTACLE", 0.4, 0.4, 0.8};
    case ObjectKind::kBarrier: return {"movable_object.barrier", "ON_ROAD_OBSTACLE", 2.4, 0.5, 1.0};
    case ObjectKind::kAnimal: return {"animal", "ANIMAL", 0.9, 0.4, 0.7};
    case ObjectKind::kDebris: return {"movable_object.debris", "ON_ROAD_OBSTACLE", 0.9, 0.8, 0.3};
    case ObjectKind::kPushablePullable:
      return {"movable_object.pushable_pullable", "OTHER_MOVER", 0.8, 0.6, 1.0};
    case ObjectKind::kBicycleRack:
      return {"static_object.bicycle_rack", "ON_ROAD_OBSTACLE", 3.0, 0.7, 1.0};
    case ObjectKind::kPoliceCar: return {"vehicle.emergency.police", "EMERGENCY_VEHICLE", 4.9, 2.0, 1.6};
    case ObjectKind::kAmbulance:
      return {"vehicle.emergency.ambulance", "EMERGENCY_VEHICLE", 6.2, 2.3, 2.7};
    case ObjectKind::kStroller: return {"human.pedestrian.stroller", "STROLLER", 0.9, 0.6, 1.0};
    case ObjectKind::kWheelchair: return {"human.pedestrian.wheelchair", "OTHER_MOVER", 1.1, 0.7, 1.3};
    case ObjectKind::kPersonalMobility:
      return {"human.pedestrian.personal_mobility", "OTHER_MOVER", 1.0, 0.6, 1.7};
    case ObjectKind::kBicyclist: return {"vehicle.bicycle", "BICYCLIST", 1.8, 0.6, 1.7};
    case ObjectKind::kMotorcyclist: return {"vehicle.motorcycle", "MOTORCYCLIST", 2.1, 0.8, 1.6};
    case ObjectKind::kMoped: return {"vehicle.motorcycle", "MOPED", 1.8, 0.7, 1.4};
    case ObjectKind::kOtherMover: return {"human.pedestrian.personal_mobility", "OTHER_MOVER", 1.0, 0.7, 1.5};
    case ObjectKind::kOnRoadObstacle: return {"movable_object.debris", "ON_ROAD_OBSTACLE", 1.0, 1.0, 0.5};
  }
  return {"", "", 0, 0, 0};
}

}  // namespace

// ---- City-like placement. ------------------------------------------------------

namespace {

// What a placement slot holds: where on the street it is and which kinds fit.
enum class SlotKind { kKerb, kTraffic, kWalker, kStander, kWorkZone, kCrossing, kCarpark };

struct KindWeight {
  ObjectKind kind;
  double weight;
};

// Mixes per slot, tuned so that the whole scene's category shares come out near
// nuScenes' (of 1.17 M annotations: car 42 %, pedestrian 18 %, barrier 13 %,
// traffic cone 8.5 %, truck 7.7 %, ..., unmapped categories ~5 %).
std::span<const KindWeight> MixFor(SlotKind slot) {
  static constexpr KindWeight kKerb[] = {
      {ObjectKind::kCar, 0.75}, {ObjectKind::kTruck, 0.2}, {ObjectKind::kTrailer, 0.03},
      {ObjectKind::kPoliceCar, 0.004}, {ObjectKind::kAmbulance, 0.001},
      {ObjectKind::kConstructionVehicle, 0.008}, {ObjectKind::kMotorcycle, 0.012},
      {ObjectKind::kMoped, 0.004}, {ObjectKind::kDebris, 0.003}, {ObjectKind::kOnRoadObstacle, 0.001}};
  static constexpr KindWeight kTraffic[] = {
      {ObjectKind::kCar, 0.6}, {ObjectKind::kTruck, 0.32}, {ObjectKind::kBusRigid, 0.05},
      {ObjectKind::kBusBendy, 0.01}, {ObjectKind::kMotorcycle, 0.02}, {ObjectKind::kMotorcyclist, 0.01},
      {ObjectKind::kBicyclist, 0.03}, {ObjectKind::kPoliceCar, 0.003}, {ObjectKind::kAmbulance, 0.001},
      {ObjectKind::kTrailer, 0.013}};
  static constexpr KindWeight kWalker[] = {
      {ObjectKind::kPedestrianAdult, 0.86}, {ObjectKind::kPedestrianChild, 0.04},
      {ObjectKind::kPoliceOfficer, 0.006}, {ObjectKind::kStroller, 0.006},
      {ObjectKind::kWheelchair, 0.005}, {ObjectKind::kPersonalMobility, 0.004},
      {ObjectKind::kOtherMover, 0.003}, {ObjectKind::kAnimal, 0.006}, {ObjectKind::kConstructionWorker, 0.02}};
  static constexpr KindWeight kStander[] = {
      {ObjectKind::kPedestrianAdult, 0.62}, {ObjectKind::kPushablePullable, 0.035},
      {ObjectKind::kBicycle, 0.04}, {ObjectKind::kBicycleRack, 0.012}, {ObjectKind::kAnimal, 0.005},
      {ObjectKind::kPedestrianChild, 0.02}, {ObjectKind::kBarrier, 0.6}};
  static constexpr KindWeight kWorkZone[] = {
      {ObjectKind::kBarrier, 0.5}, {ObjectKind::kTrafficCone, 0.4},
      {ObjectKind::kConstructionWorker, 0.07}, {ObjectKind::kConstructionVehicle, 0.03}};
  static constexpr KindWeight kCrossing[] = {
      {ObjectKind::kPedestrianAdult, 0.9}, {ObjectKind::kPedestrianChild, 0.05},
      {ObjectKind::kStroller, 0.01}, {ObjectKind::kWheelchair, 0.005}, {ObjectKind::kBicyclist, 0.02}};
  static constexpr KindWeight kCarpark[] = {{ObjectKind::kCar, 0.95}, {ObjectKind::kTruck, 0.04},
                                            {ObjectKind::kPoliceCar, 0.01}};
  switch (slot) {
    case SlotKind::kKerb: return kKerb;
    case SlotKind::kTraffic: return kTraffic;
    case SlotKind::kWalker: return kWalker;
    case SlotKind::kStander: return kStander;
    case SlotKind::kWorkZone: return kWorkZone;
    case SlotKind::kCrossing: return kCrossing;
    case SlotKind::kCarpark: return kCarpark;
  }
  return {};
}

// An oriented rectangle on the ground: centre, unit axis along its length, half sizes.
struct Rect {
  Point2 center = Point2::Zero();
  Point2 axis = Point2::UnitX();
  double half_l = 0.0, half_w = 0.0;

  std::array<Point2, 4> Corners() const {
    const Point2 side(-axis.y(), axis.x());
    return {center + half_l * axis + half_w * side, center - half_l * axis + half_w * side,
            center - half_l * axis - half_w * side, center + half_l * axis - half_w * side};
  }
  double Radius() const { return std::hypot(half_l, half_w); }
};

// Separating-axis test, `gap_m` of clearance required.
bool RectsOverlap(const Rect& a, const Rect& b, double gap_m) {
  if ((a.center - b.center).norm() > a.Radius() + b.Radius() + gap_m) return false;
  for (const Rect* r : {&a, &b})
    for (const Point2& axis : {r->axis, Point2(-r->axis.y(), r->axis.x())}) {
      auto extent = [&](const Rect& q) {
        return q.half_l * std::abs(axis.dot(q.axis)) +
               q.half_w * std::abs(axis.dot(Point2(-q.axis.y(), q.axis.x())));
      };
      if (std::abs(axis.dot(a.center - b.center)) > extent(a) + extent(b) + gap_m) return false;
    }
  return true;
}

// Disjoint valid polygons (World::placement) as one prepared multipolygon for
// containment queries.
class Region {
 public:
  Region(const Geos& geos, const std::vector<Polygon2>& polygons) : geos_(geos) {
    std::vector<GEOSGeometry*> parts;
    for (const Polygon2& p : polygons) parts.push_back(MakePolygon(geos, p).release());
    union_ = Own(geos, GEOSGeom_createCollection_r(geos.ctx(), GEOS_MULTIPOLYGON, parts.data(),
                                                   static_cast<unsigned>(parts.size())));
    prepared_ = GEOSPrepare_r(geos.ctx(), union_.get());
  }
  ~Region() { GEOSPreparedGeom_destroy_r(geos_.ctx(), prepared_); }
  Region(const Region&) = delete;
  Region& operator=(const Region&) = delete;
  bool Contains(const Rect& r) const {
    const std::array<Point2, 4> c = r.Corners();
    const GeomPtr g = MakePolygon(geos_, Polygon2{Ring(c.begin(), c.end()), {}});
    return GEOSPreparedContains_r(geos_.ctx(), prepared_, g.get()) == 1;
  }
  bool Intersects(const Rect& r) const {
    const std::array<Point2, 4> c = r.Corners();
    const GeomPtr g = MakePolygon(geos_, Polygon2{Ring(c.begin(), c.end()), {}});
    return GEOSPreparedIntersects_r(geos_.ctx(), prepared_, g.get()) == 1;
  }

 private:
  const Geos& geos_;
  GeomPtr union_;
  const GEOSPreparedGeometry* prepared_ = nullptr;
};


}  // namespace

std::span<const ObjectKind> AllObjectKinds() { return kAllKinds; }
std::string_view NuScenesCategory(ObjectKind kind) { return Info(kind).nuscenes; }
std::string_view ArgoverseClass(ObjectKind kind) { return Info(kind).argoverse; }
Eigen::Vector3d NominalSizeLwh(ObjectKind kind) {
  const KindInfo info = Info(kind);
  return {info.length_m, info.width_m, info.height_m};
}

bool BoxContains(const Box3& box, const Eigen::Vector3d& point_world) {
  const Eigen::Vector3d d = point_world - box.center_world;
  const double c = std::cos(box.yaw_rad), s = std::sin(box.yaw_rad);
  const double x = c * d.x() + s * d.y();
  const double y = -s * d.x() + c * d.y();
  return std::abs(x) <= 0.5 * box.length_m && std::abs(y) <= 0.5 * box.width_m &&
         std::abs(d.z()) <= 0.5 * box.height_m;
}

Box3 Object::BoxAt(double time_s) const {
  const double moved_s = moving() ? std::clamp(time_s, move_start_s, move_end_s) - move_start_s : 0.0;
  const Point2 xy = start_xy + velocity_mps * moved_s;
  return Box3{Eigen::Vector3d(xy.x(), xy.y(), 0.5 * height_m), yaw_rad, length_m, width_m, height_m};
}

std::vector<Box3> BoxesAt(std::span<const Object> objects, double time_s) {
  std::vector<Box3> boxes;
  boxes.reserve(objects.size());
  for (const Object& o : objects) boxes.push_back(o.BoxAt(time_s));
  return boxes;
}

std::vector<Object> PlaceObjects(const World& world, const EgoPath& path,
                                 const ObjectOptions& options, std::uint64_t seed) {
  Rng rng(SubSeed(seed, "objects"));
  const Geos geos;
  const WorldOptions& wo = world.options;
  const double half_road = 0.5 * wo.road_width_m;
  const double lane_w = world.road_map.lane_width_m;
  const double walk = wo.walkway_width_m;
  const double junction_half = half_road + wo.kerb_radius_m + 0.5;  // crossings start here
  const double end_s = std::min(path.length_m, path.speed_mps * options.duration_s);
  const double last_s = std::min(path.length_m, end_s + options.beyond_end_m);

  // Where objects may stand: vehicles on the drivable area off the
  // intersections and crossings, people on walkways or crossings, parked cars
  // in car parks.
  const Region drivable(geos, world.placement.drivable);
  const Region walkways(geos, world.placement.walkway);
  const Region carparks(geos, world.placement.carpark);
  const Region keep_out(geos, world.placement.keep_out);

  // Near the path: within reach of an ego position from the start to last_s.
  std::vector<Point2> stations;
  for (double s = 0.0; s <= last_s; s += 5.0) {
    const Pose2 p = PoseAtDistance(path, s);
    stations.emplace_back(p.x_m, p.y_m);
  }
  auto near_path = [&](const Point2& p) {
    for (const Point2& q : stations)
      if ((p - q).squaredNorm() <= options.reach_m * options.reach_m) return true;
    return false;
  };
  // The ego's swept footprint over the scene, slightly grown.
  std::vector<Rect> ego_rects;
  for (double s = 0.0; s <= end_s + 0.25; s += 0.5) {
    const Pose2 p = PoseAtDistance(path, s);
    ego_rects.push_back(Rect{{p.x_m, p.y_m}, {std::cos(p.yaw_rad), std::sin(p.yaw_rad)}, 2.45, 1.1});
  }

  // Placed objects: their footprint over the whole scene (movers: start to
  // the end of their run) and a lockstep group (movers of one lane or path
  // keep their spacing, so only their start footprints must be apart).
  struct Placed {
    Rect start, swept;
    int group = -1;
    double run_m = 0.0;  // how far it may move
  };
  std::vector<Object> objects;
  std::vector<Placed> placed;
  std::vector<ObjectKind> pending(kAllKinds.begin(), kAllKinds.end());
  auto draw = [&](SlotKind slot) {
    const std::span<const KindWeight> mix = MixFor(slot);
    for (const ObjectKind kind : pending)  // every kind first, where it fits
      for (const KindWeight& kw : mix)
        if (kw.kind == kind) return kind;
    double total = 0.0;
    for (const KindWeight& kw : mix) total += kw.weight;
    double pick = rng.Uniform(0.0, total);
    for (const KindWeight& kw : mix) {
      if (pick < kw.weight) return kw.kind;
      pick -= kw.weight;
    }
    return mix.back().kind;
  };
  auto fits = [&](const Placed& p) {
    if (!near_path(p.start.center)) return false;
    for (const Rect& e : ego_rects)
      if (RectsOverlap(p.swept, e, 0.0)) return false;
    for (const Placed& q : placed) {
      const bool lockstep = p.group >= 0 && p.group == q.group;
      if (RectsOverlap(lockstep ? p.start : p.swept, lockstep ? q.start : q.swept, lockstep ? 1.0 : 0.2))
        return false;
    }
    return true;
  };
  enum class Ground { kRoad, kWalkway, kCrossing, kCarpark };
  // Tries `kind` centred at `at`, heading `dir` (unit), running `run_m` along
  // it at `speed` (0 = static); false when it does not fit.
  auto add = [&](ObjectKind kind, const Point2& at, const Point2& dir, double yaw_jitter,
                 Ground ground, int group, double run_m, const Region* inside) {
    const KindInfo info = Info(kind);
    auto jitter = [&](double v) { return std::round(v * rng.Uniform(0.95, 1.05) * 1000.0) / 1000.0; };
    Object obj;
    obj.kind = kind;
    obj.length_m = jitter(info.length_m);
    obj.width_m = jitter(info.width_m);
    obj.height_m = jitter(info.height_m);
    const double yaw = std::atan2(dir.y(), dir.x()) + yaw_jitter;
    const Point2 axis(std::cos(yaw), std::sin(yaw));
    Placed p;
    p.start = Rect{at, axis, 0.5 * obj.length_m, 0.5 * obj.width_m};
    p.swept = p.start;
    p.swept.center += 0.5 * run_m * dir;
    p.swept.half_l += 0.5 * run_m;
    p.group = group;
    p.run_m = run_m;
    if (ground == Ground::kRoad && (!drivable.Contains(p.swept) || keep_out.Intersects(p.swept)))
      return false;
    if (inside != nullptr && !inside->Contains(p.swept)) return false;
    if (!fits(p)) return false;
    obj.start_xy = at;
    obj.yaw_rad = std::remainder(yaw, 2 * std::numbers::pi);
    std::erase(pending, kind);
    placed.push_back(p);
    objects.push_back(obj);
    return true;
  };
  std::vector<double> group_speed;
  auto new_group = [&](double speed) {
    group_speed.push_back(speed);
    return static_cast<int>(group_speed.size()) - 1;
  };

  // The grid's streets: kerbs, lanes and walkways on both sides.
  const double side_sign = wo.drive_on_left ? 1.0 : -1.0;  // side of the centreline carrying +d traffic
  const double s_road = junction_half + 3.0 + 2.5;          // past the crossing and stop line
  const double s_walk = junction_half + 0.5;
  for (int a = 0; a < static_cast<int>(world.junctions.size()); ++a)
    for (const int b : world.neighbors[a]) {
      if (a > b) continue;
      const Point2 pa = world.junctions[a];
      const Point2 d = (world.junctions[b] - pa).normalized();
      const double length = (world.junctions[b] - pa).norm();
      const Point2 n(-d.y(), d.x());
      auto at = [&](double s, double u) -> Point2 { return pa + s * d + u * n; };
      // Skip streets nowhere near the path.
      bool street_near = false;
      for (double s = 0; s <= length && !street_near; s += 10.0) street_near = near_path(at(s, 0));
      if (!street_near) continue;
      for (const double side : {1.0, -1.0}) {
        const Point2 travel = side == side_sign ? d : Point2(-d);
        // Travel runs from s_from to s_to along the street.
        const bool forward = side == side_sign;
        auto along = [&](double t) { return forward ? t : length - t; };  // t: distance travelled
        // Work zone: a stretch of the parking lane behind a line of barriers,
        // cones at its ends, workers inside, a construction vehicle after it.
        double zone_lo = -1, zone_hi = -1;
        const bool zone_pending = std::find(pending.begin(), pending.end(), ObjectKind::kBarrier) != pending.end() ||
                                  std::find(pending.begin(), pending.end(), ObjectKind::kTrafficCone) != pending.end();
        if (rng.Chance(options.work_zone_chance) || zone_pending) {
          const double zone_len = rng.Uniform(20.0, 36.0);
          if (length - 2 * s_road > zone_len + 12.0) {
            zone_lo = rng.Uniform(s_road + 6.0, length - s_road - zone_len - 6.0);
            zone_hi = zone_lo + zone_len;
            const double u_line = side * (lane_w + 0.55);
            for (double t = zone_lo + 1.3; t + 1.2 <= zone_hi; t += 2.55)
              add(ObjectKind::kBarrier, at(along(t), u_line), travel, rng.Uniform(-0.02, 0.02),
                  Ground::kRoad, -1, 0.0, nullptr);
            // The walkway beside it closed too, by a second line along its kerb.
            for (double t = zone_lo + 1.3; t + 1.2 <= zone_hi; t += 2.55)
              add(ObjectKind::kBarrier, at(along(t), side * (half_road + 0.4)), travel,
                  rng.Uniform(-0.02, 0.02), Ground::kWalkway, -1, 0.0, &walkways);
            for (const double t : {zone_lo - 0.8, zone_hi + 0.8})
              for (const double u : {lane_w + 0.4, lane_w + 1.3})
                add(ObjectKind::kTrafficCone, at(along(t), side * u), travel, 0.0, Ground::kRoad, -1, 0.0,
                    nullptr);
            for (double t = zone_lo; t <= zone_hi; t += 6.0)
              add(ObjectKind::kTrafficCone, at(along(t), side * (lane_w - 0.15)), travel, 0.0,
                  Ground::kRoad, -1, 0.0, nullptr);
            for (int k = 0, workers = 1 + rng.Below(3); k < workers; ++k)
              add(ObjectKind::kConstructionWorker,
                  at(along(rng.Uniform(zone_lo + 2, zone_hi - 2)), side * (half_road - 0.6)),
                  Point2(rng.Chance(0.5) ? travel : Point2(-travel)), rng.Uniform(-0.5, 0.5),
                  Ground::kRoad, -1, 0.0, nullptr);
            add(ObjectKind::kConstructionVehicle, at(along(zone_hi + 6.0), side * (half_road - 1.5)),
                travel, 0.0, Ground::kRoad, -1, 0.0, nullptr);
          }
        }
        auto in_zone = [&](double s_lo, double s_hi) {
          return zone_lo >= 0 && s_hi > std::min(along(zone_lo), along(zone_hi)) - 10.0 &&
                 s_lo < std::max(along(zone_lo), along(zone_hi)) + 10.0;
        };
        // Parked vehicles bumper to bumper along the kerb.
        for (double t = s_road + rng.Uniform(0.0, 3.0); t < length - s_road;) {
          if (!rng.Chance(options.parking_occupancy)) {
            // An empty kerb space, sometimes kept free by a cone or two.
            if (rng.Chance(options.kerb_cone_chance))
              for (int k = 0, count = 1 + rng.Below(2); k < count; ++k)
                add(ObjectKind::kTrafficCone, at(along(t + 1.0 + 1.5 * k), side * (half_road - 1.0)), travel,
                    0.0, Ground::kRoad, -1, 0.0, nullptr);
            t += rng.Uniform(3.0, 8.0);
            continue;
          }
          const ObjectKind kind = draw(SlotKind::kKerb);
          const double len = NominalSizeLwh(kind).x();
          const double width = NominalSizeLwh(kind).y();
          const double s = along(t + 0.5 * len);
          if (!in_zone(s - len, s + len))
            add(kind, at(s, side * (half_road - 0.25 - 0.5 * width * 1.05)), travel,
                rng.Uniform(-0.03, 0.03), Ground::kRoad, -1, 0.0, nullptr);
          t += len * 1.05 + rng.Uniform(0.6, 3.0);
        }
        // Traffic in the driving lane: one speed per lane (some lanes stand
        // still at a red light), running until the first reaches the lane end.
        {
          const double speed = rng.Chance(0.25) ? 0.0 : rng.Uniform(3.0, 8.0);
          const int group = new_group(speed);
          for (double t = s_road + rng.Uniform(0.0, 10.0); t < length - s_road;) {
            if (!rng.Chance(options.traffic_occupancy)) {
              t += rng.Uniform(8.0, 20.0);
              continue;
            }
            const ObjectKind kind = draw(SlotKind::kTraffic);
            const double len = NominalSizeLwh(kind).x();
            const double run = speed > 0 ? std::max(0.0, length - s_road - t - len) : 0.0;
            add(kind, at(along(t + 0.5 * len), side * 0.6 * lane_w), travel, 0.0, Ground::kRoad,
                speed > 0 ? group : -1, run, nullptr);
            t += len + rng.Uniform(4.0, 18.0);
          }
        }
        // Walkway: walkers on its inner line (one pace and direction per
        // line), people and things standing on its outer line.
        {
          const double pace = rng.Uniform(1.0, 1.6);
          const bool with_d = rng.Chance(0.5);
          const int group = new_group(pace);
          for (double t = s_walk + rng.Uniform(0.0, 4.0); t < length - s_walk; t += rng.Uniform(2.0, 12.0)) {
            if (!rng.Chance(options.walker_occupancy)) continue;
            const double s = with_d ? t : length - t;
            const double run = std::max(0.0, length - s_walk - t - 1.0);
            add(draw(SlotKind::kWalker), at(s, side * (half_road + 0.27 * walk)),
                with_d ? d : Point2(-d), 0.0, Ground::kWalkway, group, run, &walkways);
          }
          for (double s = s_walk + rng.Uniform(0.0, 4.0); s < length - s_walk; s += rng.Uniform(2.0, 10.0)) {
            if (!rng.Chance(options.stander_occupancy)) continue;
            const ObjectKind kind = draw(SlotKind::kStander);
            const bool lengthwise = kind == ObjectKind::kBicycleRack || kind == ObjectKind::kBarrier ||
                                    kind == ObjectKind::kBicycle;
            add(kind, at(s, side * (half_road + 0.72 * walk)),
                lengthwise ? d : Point2(rng.Chance(0.5) ? n : Point2(-n)), rng.Uniform(-0.3, 0.3),
                Ground::kWalkway, -1, 0.0, &walkways);
          }
        }
      }
    }

  // People on the crossings, crossing together from one kerb towards the other.
  for (int a = 0; a < static_cast<int>(world.junctions.size()); ++a)
    for (const int b : world.neighbors[a]) {
      if (!rng.Chance(options.crossing_chance)) continue;
      const Point2 p = world.junctions[a];
      const Point2 d = (world.junctions[b] - p).normalized();
      const double s = junction_half + 1.5;  // the crossing's middle
      if (!near_path(p + s * d)) continue;
      const Point2 dir = (rng.Chance(0.5) ? 1.0 : -1.0) * Point2(-d.y(), d.x());
      const int group = new_group(1.3);
      for (int m = 0, count = 1 + rng.Below(3); m < count; ++m) {
        const double behind = rng.Uniform(0.0, 2.0);  // from the near kerb
        const Point2 from = p + (s + rng.Uniform(-1.0, 1.0)) * d - (half_road - 0.6 - behind) * dir;
        add(draw(SlotKind::kCrossing), from, dir, 0.0, Ground::kCrossing, group,
            2 * half_road - 2.0 - behind, nullptr);
      }
    }

  // Car parks: rows of stalls, part filled.
  for (const MapFeature& f : world.features) {
    if (f.layer != MapLayer::kCarpark || !f.valid) continue;
    Point2 lo = Point2::Constant(1e300), hi = Point2::Constant(-1e300);
    for (const Point2& q : f.polygon.exterior) lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
    constexpr double kStallW = 2.7, kStallD = 5.4, kAisle = 6.5;
    for (double y = lo.y() + 1.0; y + 2 * kStallD <= hi.y(); y += 2 * kStallD + kAisle)
      for (int row = 0; row < 2; ++row)
        for (double x = lo.x() + 1.0 + 0.5 * kStallW; x + 0.5 * kStallW <= hi.x(); x += kStallW) {
          if (!rng.Chance(options.carpark_occupancy)) continue;
          const Point2 centre(x, y + (row + 0.5) * kStallD);
          if (!near_path(centre)) continue;
          add(draw(SlotKind::kCarpark), centre, Point2(0.0, row == 0 ? 1.0 : -1.0),
              rng.Uniform(-0.05, 0.05), Ground::kCarpark, -1, 0.0, &carparks);
        }
  }

  // The stopped vehicle ahead in the ego lane, beyond where the ego stops.
  for (double s = end_s + 12.0; s < std::min(path.length_m, end_s + 40.0); s += 2.0) {
    const Pose2 pose = PoseAtDistance(path, s + 4.0);
    if (PoseAtDistance(path, s).yaw_rad != pose.yaw_rad) continue;  // on a straight only
    if (add(ObjectKind::kTruck, {pose.x_m, pose.y_m}, {std::cos(pose.yaw_rad), std::sin(pose.yaw_rad)},
            0.0, Ground::kRoad, -1, 0.0, nullptr))
      break;
  }

  // Movers of one group share one motion window, so they keep their spacing;
  // it ends before any of them runs out of its swept footprint.
  std::vector<double> window_end_s(group_speed.size(), options.duration_s);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const int g = placed[i].group;
    if (g < 0 || group_speed[g] <= 0.0) continue;
    window_end_s[g] = std::min(window_end_s[g], placed[i].run_m / group_speed[g]);
  }
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const int g = placed[i].group;
    if (g < 0 || group_speed[g] <= 0.0 || window_end_s[g] <= 0.0) continue;
    objects[i].velocity_mps = group_speed[g] * placed[i].start.axis;
    objects[i].move_start_s = 0.0;
    objects[i].move_end_s = window_end_s[g];
  }
  return objects;
}

}  // namespace bev::synth
