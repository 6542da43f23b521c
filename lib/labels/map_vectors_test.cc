#include "labels/map_vectors.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "labels/label_view.h"

namespace bev::labels {
namespace {

using geom::Point2;

// The ego sits at world (100, 50) with yaw 0: world = ego + (100, 50), so
// every expected point below is the hand-made map's ego coordinates.
constexpr double kEgoX = 100, kEgoY = 50;

Point2 World(double x, double y) { return Point2(kEgoX + x, kEgoY + y); }

scene::MapPolygon Rect(const char* layer, const char* token, double x0, double y0, double x1, double y1) {
  scene::MapPolygon p;
  p.layer = layer;
  p.token = token;
  p.world.exterior = {World(x0, y0), World(x1, y0), World(x1, y1), World(x0, y1)};
  return p;
}

scene::MapLine Line(const char* layer, const char* token, std::vector<Point2> ego) {
  scene::MapLine line{layer, {}, token};
  for (const Point2& p : ego) line.world.push_back(World(p.x(), p.y()));
  return line;
}

scene::Sample EgoSample() {
  scene::Sample sample;
  sample.world_from_ego = geom::Rigid3::Identity();
  sample.world_from_ego.translation() = Eigen::Vector3d(kEgoX, kEgoY, 0);
  return sample;
}

LayerSet HdMapNetLayers(double width_m) {
  LayerSet set;
  set.layers = {{"divider", {.map_lines = {"road_divider", "lane_divider"}, .line_width_m = width_m}},
                {"ped_crossing", {.map_polygon_boundaries = {"ped_crossing"}, .line_width_m = width_m}},
                {"boundary", {.map_polygon_boundaries = {"road_segment", "lane"}, .line_width_m = width_m}}};
  return set;
}

// The same polyline up to direction (GEOS picks a ring's orientation).
bool SamePolyline(std::vector<Point2> got, const std::vector<Point2>& want) {
  const auto equal = [&](const std::vector<Point2>& a) {
    if (a.size() != want.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i)
      if ((a[i] - want[i]).norm() > 1e-9) return false;
    return true;
  };
  if (equal(got)) return true;
  std::reverse(got.begin(), got.end());
  return equal(got);
}

// A closed ring (last = first) equal to `want` (open) up to start and direction.
bool SameRing(const std::vector<Point2>& got, const std::vector<Point2>& want) {
  if (got.size() != want.size() + 1 || (got.front() - got.back()).norm() > 1e-12) return false;
  const std::size_t n = want.size();
  for (std::size_t shift = 0; shift < n; ++shift)
    for (int dir : {1, -1}) {
      bool all = true;
      for (std::size_t i = 0; i < n && all; ++i) {
        const std::size_t j = (shift + n + dir * static_cast<long>(i) % static_cast<long>(n)) % n;
        all = (got[i] - want[j]).norm() <= 1e-9;
      }
      if (all) return true;
    }
  return false;
}

struct HandMap {
  std::vector<scene::MapPolygon> polygons;
  std::vector<scene::MapLine> lines;
};

// The map of the vector tests, in ego coordinates of the hdmapnet view
// x in [-30, 30], y in [-15, 15].
HandMap VectorMap() {
  HandMap m;
  m.lines.push_back(Line("lane_divider", "ld1", {{-40, 0}, {10, 0}}));  // cut at x = -30
  // Down out of the view through y = -15 and back: two elements.
  m.lines.push_back(Line("road_divider", "rd1", {{0, -10}, {10, -20}, {20, -10}}));
  m.lines.push_back(Line("road_divider", "far", {{100, 100}, {110, 100}}));  // nowhere near
  m.polygons.push_back(Rect("ped_crossing", "pc1", 5, -6, 8, 6));
  // A road segment across the view and a lane widening it: one union.
  m.polygons.push_back(Rect("road_segment", "rs1", -50, -8, 50, 8));
  m.polygons.push_back(Rect("lane", "ln1", -10, -12, 10, 12));
  return m;
}

TEST(MapVectorsTest, HandMadeMapGivesTheClippedPolylinesExactly) {
  const HandMap hand = VectorMap();
  const MapIndex map(hand.polygons, hand.lines);
  const LayerSet layers = HdMapNetLayers(0.75);
  const scene::Sample sample = EgoSample();
  const geom::View view = GroundViewOf(sample, geom::ViewFrame::kEgo, {-30, 30, -15, 15, 0.15});
  const std::vector<MapElement> elements = MapVectorsInView(map, layers, view, {});
  ASSERT_EQ(elements.size(), 6u);

  // Dividers by the layer's sources as listed (road_divider, then
  // lane_divider), each in map order, cut at the edges.
  // (0,-10)->(10,-20) meets y = -15 at x = 5; (10,-20)->(20,-10) at x = 15.
  EXPECT_EQ(elements[0].layer, 0);
  EXPECT_FALSE(elements[0].line.closed);
  EXPECT_TRUE(SamePolyline(elements[0].line.points, {{0, -10}, {5, -15}}));
  EXPECT_TRUE(SamePolyline(elements[1].line.points, {{15, -15}, {20, -10}}));
  EXPECT_EQ(elements[0].tokens, std::vector<std::string>{"rd1"});
  EXPECT_EQ(elements[1].tokens, std::vector<std::string>{"rd1"});
  EXPECT_TRUE(SamePolyline(elements[2].line.points, {{-30, 0}, {10, 0}}));
  EXPECT_EQ(elements[2].line.points[0].x(), -30.0) << "cut exactly at the view's edge";
  EXPECT_EQ(elements[2].tokens, std::vector<std::string>{"ld1"});

  // The crossing lies inside: one closed ring, its first point repeated.
  EXPECT_EQ(elements[3].layer, 1);
  EXPECT_TRUE(elements[3].line.closed);
  EXPECT_TRUE(SameRing(elements[3].line.points, {{5, -6}, {8, -6}, {8, 6}, {5, 6}}));
  EXPECT_EQ(elements[3].tokens, std::vector<std::string>{"pc1"});

  // The road's outline leaves through x = +-30: two open pieces, the union's
  // corners at the lane's edges, and never the cut at x = +-31 where the
  // polygons were clipped before the union.
  const std::vector<Point2> lower = {{-30, -8}, {-10, -8}, {-10, -12}, {10, -12}, {10, -8}, {30, -8}};
  const std::vector<Point2> upper = {{-30, 8}, {-10, 8}, {-10, 12}, {10, 12}, {10, 8}, {30, 8}};
  for (int e : {4, 5}) {
    EXPECT_EQ(elements[e].layer, 2);
    EXPECT_FALSE(elements[e].line.closed);
    EXPECT_TRUE(SamePolyline(elements[e].line.points, lower) || SamePolyline(elements[e].line.points, upper))
        << "element " << e;
    EXPECT_EQ(elements[e].tokens, (std::vector<std::string>{"ln1", "rs1"}));
  }
  EXPECT_NE(SamePolyline(elements[4].line.points, lower), SamePolyline(elements[5].line.points, lower));
}

TEST(MapVectorsTest, ResampledElementsAreEquallySpacedAndKeepTheirEnds) {
  const HandMap hand = VectorMap();
  const MapIndex map(hand.polygons, hand.lines);
  const LayerSet layers = HdMapNetLayers(0.75);
  const scene::Sample sample = EgoSample();
  const geom::View view = GroundViewOf(sample, geom::ViewFrame::kEgo, {-30, 30, -15, 15, 0.15});
  const std::vector<MapElement> as_clipped = MapVectorsInView(map, layers, view, {});
  const std::vector<MapElement> resampled = MapVectorsInView(map, layers, view, {.points_per_element = 11});
  ASSERT_EQ(resampled.size(), as_clipped.size());
  for (std::size_t e = 0; e < resampled.size(); ++e) {
    const std::vector<Point2>& p = resampled[e].line.points;
    const std::vector<Point2>& q = as_clipped[e].line.points;
    ASSERT_EQ(p.size(), 11u);
    EXPECT_EQ(p.front(), q.front());
    EXPECT_EQ(p.back(), q.back());
    // Length of the clipped element, by hand from its vertices.
    double length = 0;
    for (std::size_t i = 1; i < q.size(); ++i) length += (q[i] - q[i - 1]).norm();
    // Equal arc-length steps: along a straight run each chord is length / 10;
    // a chord across a corner is shorter. Arc positions are checked via the
    // divider (straight) and the crossing ring's known perimeter.
    for (std::size_t i = 1; i < p.size(); ++i) EXPECT_LE((p[i] - p[i - 1]).norm(), length / 10 + 1e-9);
  }
  // The straight lane divider: exactly every 4 m from x = -30 to 10.
  for (int i = 0; i < 11; ++i) {
    EXPECT_NEAR(resampled[2].line.points[i].x(), -30 + 4 * i, 1e-9);
    EXPECT_NEAR(resampled[2].line.points[i].y(), 0, 1e-12);
  }
  // The crossing's 30 m perimeter in 10 steps of 3 m: the corners (3 m and
  // 12 m sides) fall on sample points 0, 1, 5, 6 (arc 0, 3, 15, 18).
  const std::vector<Point2>& ring = resampled[3].line.points;
  EXPECT_EQ(ring.front(), ring.back());
  int corners = 0;
  for (const Point2& c : {Point2(5, -6), Point2(8, -6), Point2(8, 6), Point2(5, 6)})
    for (const Point2& s : ring) corners += (s - c).norm() < 1e-9;
  EXPECT_GE(corners, 4);
}

// Distance from p to segment [a, b], by hand.
double SegmentDistance(const Point2& p, const Point2& a, const Point2& b) {
  const Point2 d = b - a;
  const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (a + t * d - p).norm();
}

double RingDistance(const Point2& p, const std::vector<Point2>& ring) {
  double d = 1e300;
  for (std::size_t i = 0; i < ring.size(); ++i) d = std::min(d, SegmentDistance(p, ring[i], ring[(i + 1) % ring.size()]));
  return d;
}

TEST(MapBoundaryRasterTest, BoundaryAndCrossingOutlinesSetTheCellsWithinHalfTheWidth) {
  HandMap hand;
  // A road whose left end (x = -20) and the cut at the grid's edge must not
  // be drawn; a lane widening it to the right, past the grid's edge.
  hand.polygons.push_back(Rect("road_segment", "rs", -20, -4, 5, 4));
  hand.polygons.push_back(Rect("lane", "ln", 0, -2, 12, 3));
  // Two overlapping crossings: one outline round both.
  hand.polygons.push_back(Rect("ped_crossing", "a", -6, -1, -3, 2));
  hand.polygons.push_back(Rect("ped_crossing", "b", -4, 1, -2, 3));
  const MapIndex map(hand.polygons, {});
  const LayerSet layers = HdMapNetLayers(0.75);
  const scene::Sample sample = EgoSample();
  LabelContext context;
  context.layers = &layers;
  context.map = &map;
  const geom::GroundGrid grid{-10, 10, -5, 5, 0.5};
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, grid)};
  LabelStats stats;
  // No sweep: every cell INVALID (bit 3); the layers are what is checked.
  const LabelBits label = SampleLabeler(sample, context, views, &stats).Label<std::uint16_t>(0, -1);
  // The outlines of the unions, written out by hand.
  const std::vector<Point2> road = {{-20, -4}, {5, -4}, {5, -2}, {12, -2}, {12, 3}, {5, 3}, {5, 4}, {-20, 4}};
  const std::vector<Point2> crossing = {{-6, -1}, {-3, -1}, {-3, 1}, {-2, 1}, {-2, 3}, {-4, 3}, {-4, 2}, {-6, 2}};
  int boundary_cells = 0, crossing_cells = 0;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 20; ++j) {
      const Point2 c(-10 + (i + 0.5) * 0.5, -5 + (j + 0.5) * 0.5);
      const bool near_road = RingDistance(c, road) <= 0.375;
      const bool near_crossing = RingDistance(c, crossing) <= 0.375;
      EXPECT_EQ((label.at(i, j) >> 1) & 1, near_crossing) << c.transpose();
      EXPECT_EQ((label.at(i, j) >> 2) & 1, near_road) << c.transpose();
      EXPECT_EQ(label.at(i, j) & 1, 0) << "no dividers";
      boundary_cells += near_road;
      crossing_cells += near_crossing;
    }
  // Cell centres sit 0.25 m off the integer edges, so each edge metre sets
  // 2 cells on each side of it: the road's visible outline is y = -4 and 4 from
  // x = -10 to 5 (15 m each), the steps at x = 5 (2 m + 1 m), y = -2 and 3 from
  // 5 to 10 (5 m each): 2 x (15 + 15 + 3 + 10) = 86 cells, minus the corner
  // overlaps, plus the corner cells; the hand distances above are the truth,
  // this only guards against an empty layer.
  EXPECT_GT(boundary_cells, 80);
  EXPECT_GT(crossing_cells, 30);
  // Spot checks: the road's left end at x = -20 is off the grid; the grid's own
  // edge x = -10 is not an outline: cell (0, 10) at (-9.75, 0.25) is clear.
  EXPECT_EQ((label.at(0, 10) >> 2) & 1, 0);
  EXPECT_EQ((label.at(0, 2) >> 2) & 1, 1);  // (-9.75, -3.75): 0.25 from y = -4
  // Inside the crossings' overlap (-3.5, 1.5): 0.5 from every edge, clear.
  EXPECT_EQ((label.at(13, 13) >> 1) & 1, 0);
}

TEST(MapBoundaryRasterTest, LineWidthWidensTheOutline) {
  HandMap hand;
  hand.polygons.push_back(Rect("road_segment", "rs", -20, -4, 20, 4));
  const MapIndex map(hand.polygons, {});
  const scene::Sample sample = EgoSample();
  const geom::GroundGrid grid{-10, 10, -5, 5, 0.5};
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, grid)};
  for (double width : {0.75, 1.6}) {
    const LayerSet layers = HdMapNetLayers(width);
    LabelContext context;
    context.layers = &layers;
    context.map = &map;
    LabelStats stats;
    const LabelBits label = SampleLabeler(sample, context, views, &stats).Label<std::uint16_t>(0, -1);
    int cells = 0;
    for (int i = 0; i < 40; ++i)
      for (int j = 0; j < 20; ++j) cells += (label.at(i, j) >> 2) & 1;
    // Two 20 m edges; centres 0.25 and 0.75 off them: 0.75 m wide takes one
    // column on each side (2 per edge), 1.6 m takes two (4 per edge).
    EXPECT_EQ(cells, width < 1 ? 2 * 40 * 2 : 2 * 40 * 4) << width;
  }
}

}  // namespace
}  // namespace bev::labels

namespace bev::labels {
namespace {

TEST(RecordFilterTest, WhereKeepsOnlyMatchingRecordsInRastersOutlinesAndVectors) {
  // Two road segments side by side, one an intersection; two stop lines of
  // different types; two dividers of different kinds of lane.
  std::vector<scene::MapPolygon> polygons;
  const auto rect = [&](const char* layer, const char* token, double x0, double x1, RecordField field) {
    scene::MapPolygon p;
    p.layer = layer;
    p.token = token;
    p.world.exterior = {{x0, -2}, {x1, -2}, {x1, 2}, {x0, 2}};
    p.fields = {field};
    polygons.push_back(std::move(p));
  };
  rect("road_segment", "cross", 1, 4, {"is_intersection", "true", true});
  rect("road_segment", "plain", 4, 8, {"is_intersection", "false", true});
  rect("stop_line", "ped", -8, -7, {"stop_line_type", "PED_CROSSING", false});
  rect("stop_line", "light", -6, -5, {"stop_line_type", "TRAFFIC_LIGHT", false});
  std::vector<scene::MapLine> lines = {{"lane_divider", {{-9, 5}, {9, 5}}, "car", {{"lane_type", "CAR", false}}},
                                       {"lane_divider", {{-9, -5}, {9, -5}}, "bus", {{"lane_type", "BUS", false}}}};
  const MapIndex map(polygons, lines);
  const RecordField yes{"is_intersection", "true", true};
  LayerSet set;
  set.layers = {{"intersection", {.map_polygons = {"road_segment"}, .where = {{"is_intersection", {yes}}}}},
                {"stop", {.map_polygons = {"stop_line"},
                          .where = {{"stop_line_type", {{"stop_line_type", "PED_CROSSING", false},
                                                        {"stop_line_type", "TURN_STOP", false}}}}}},
                {"car_divider", {.map_lines = {"lane_divider"}, .line_width_m = 0.5,
                                 .where = {{"lane_type", {{"lane_type", "CAR", false}}}}}},
                {"intersection_edge", {.map_polygon_boundaries = {"road_segment"}, .line_width_m = 0.5,
                                       .where = {{"is_intersection", {yes}}}}},
                // The string "true" is not the boolean true.
                {"typed", {.map_polygons = {"road_segment"},
                           .where = {{"is_intersection", {{"is_intersection", "true", false}}}}}}};
  scene::Sample sample;
  LabelContext context;
  context.layers = &set;
  context.map = &map;
  const geom::View views[] = {GroundViewOf(sample, geom::ViewFrame::kEgo, {-10, 10, -10, 10, 0.5})};
  LabelStats stats;
  const LabelBits label = SampleLabeler(sample, context, views, &stats).Label<std::uint16_t>(0, -1);
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) {
      const double x = -10 + (i + 0.5) * 0.5, y = -10 + (j + 0.5) * 0.5;
      const bool in_rows = std::abs(y) < 2;
      EXPECT_EQ(label.at(i, j) & 1, in_rows && x > 1 && x < 4) << x << "," << y;
      EXPECT_EQ((label.at(i, j) >> 1) & 1, in_rows && x > -8 && x < -7) << x << "," << y;
      // The CAR divider (-9, 5) -> (9, 5) only, by hand distance.
      EXPECT_EQ((label.at(i, j) >> 2) & 1, std::hypot(std::max({-9 - x, x - 9, 0.0}), y - 5) <= 0.25)
          << x << "," << y;
      // The intersection's outline alone: [1, 4] x [-2, 2], 0.25 m either side.
      const double dx = std::max({1 - x, x - 4, 0.0}), dy = std::max({-2 - y, y - 2, 0.0});
      const bool inside = x > 1 && x < 4 && std::abs(y) < 2;
      const double d = inside ? std::min({x - 1, 4 - x, y + 2, 2 - y}) : std::hypot(dx, dy);
      EXPECT_EQ((label.at(i, j) >> 3) & 1, d <= 0.25) << x << "," << y;
      EXPECT_EQ((label.at(i, j) >> 4) & 1, 0) << x << "," << y;
    }
  // The vectors follow the same filter.
  const std::vector<MapElement> vectors = MapVectorsInView(map, set, views[0], {});
  std::vector<std::string> tokens;
  for (const MapElement& e : vectors) tokens.insert(tokens.end(), e.tokens.begin(), e.tokens.end());
  EXPECT_EQ(tokens, (std::vector<std::string>{"cross", "ped", "car", "cross"}));
}

}  // namespace
}  // namespace bev::labels
