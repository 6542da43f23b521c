#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "raster/fill_polygon.h"

namespace bev::raster {
namespace {

using geom::Point2;
using geom::Polygon2;
using geom::Ring;

// Far row first, as a viewer draws it.
std::string Draw(const Mask& mask) {
  std::string out;
  for (int row = mask.spec().rows - 1; row >= 0; --row) {
    for (int col = 0; col < mask.spec().cols; ++col) out += mask.at(row, col) ? '#' : '.';
    out += '\n';
  }
  return out;
}

// The test's own oracle: crossing number of a ray towards +x.
bool InRing(const Ring& ring, double x, double z) {
  bool inside = false;
  for (std::size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
    const Point2& a = ring[i];
    const Point2& b = ring[j];
    if ((a.y() > z) != (b.y() > z) && x < (b.x() - a.x()) * (z - a.y()) / (b.y() - a.y()) + a.x())
      inside = !inside;
  }
  return inside;
}

bool InPolygon(const Polygon2& p, double x, double z) {
  if (!InRing(p.exterior, x, z)) return false;
  for (const Ring& h : p.holes)
    if (InRing(h, x, z)) return false;
  return true;
}

Mask Oracle(const Polygon2& p, const GridSpec& spec) {
  Mask mask(spec, 0);
  for (int r = 0; r < spec.rows; ++r)
    for (int c = 0; c < spec.cols; ++c)
      mask.at(r, c) = InPolygon(p, spec.CenterX(c), spec.CenterZ(r));
  return mask;
}

int Count(const Mask& m) {
  int n = 0;
  for (std::size_t i = 0; i < m.size(); ++i) n += m.data()[i] != 0;
  return n;
}

// 6 cols x 4 rows of 1 m, x in [0, 6), z in [0, 4).
const GridSpec kSmall{.x_min_m = 0, .z_min_m = 0, .resolution_m = 1, .rows = 4, .cols = 6};

TEST(FillPolygonTest, ConcaveUShapeLeavesNotchEmpty) {
  // Notch walls at x = 1.6 and 4.4 lie between centres (1.5 | 2.5, 3.5 | 4.5)
  // and its floor at z = 1.2 between 0.5 and 1.5: floor()-style corner
  // sampling would put the notch walls one column off.
  const Polygon2 u = {{{0, 0}, {6, 0}, {6, 4}, {4.4, 4}, {4.4, 1.2}, {1.6, 1.2}, {1.6, 4}, {0, 4}},
                      {}};
  Mask mask(kSmall);
  FillPolygon(u, 1, &mask);
  EXPECT_EQ(Draw(mask),
            "##..##\n"
            "##..##\n"
            "##..##\n"
            "######\n");
}

// A 10 m x 8 m window at 0.5 m, off-centre like a camera grid.
const GridSpec kGrid{.x_min_m = -5, .z_min_m = 1, .resolution_m = 0.5, .rows = 16, .cols = 20};

TEST(FillPolygonTest, LShapeMatchesCentreInPolygonOracle) {
  const Polygon2 l = {
      {{-3.3, 1.7}, {3.1, 1.7}, {3.1, 3.35}, {-1.4, 3.35}, {-1.4, 7.9}, {-3.3, 7.9}}, {}};
  Mask mask(kGrid);
  FillPolygon(l, 1, &mask);
  EXPECT_EQ(Draw(mask), Draw(Oracle(l, kGrid)));
  // The foot spans centres x in {-3.25 .. 2.75} (13), z in {1.75 .. 3.25} (4);
  // the leg x in {-3.25 .. -1.75} (4), z in {3.75 .. 7.75} (9).
  EXPECT_EQ(Count(mask), 13 * 4 + 4 * 9);
}

TEST(FillPolygonTest, HoledPolygonMatchesOracle) {
  const Polygon2 holed = {{{-4.1, 1.3}, {4.2, 1.6}, {3.9, 8.7}, {-3.8, 8.2}},
                          {{{-1.9, 3.1}, {1.7, 3.4}, {0.2, 6.6}}}};
  Mask mask(kGrid);
  FillPolygon(holed, 1, &mask);
  const Mask expected = Oracle(holed, kGrid);
  EXPECT_EQ(Draw(mask), Draw(expected));
  Polygon2 no_hole = holed;
  no_hole.holes.clear();
  EXPECT_GT(Count(Oracle(no_hole, kGrid)), Count(expected));  // the hole clears cells
}

TEST(FillPolygonTest, PolygonLargerThanGridIsClipped) {
  const Polygon2 huge = {{{-1000, -1000}, {1000, -1000}, {1000, 1000}, {-1000, 1000}}, {}};
  Mask mask(kGrid);
  FillPolygon(huge, 1, &mask);
  EXPECT_EQ(Count(mask), kGrid.num_cells());
}

TEST(FillPolygonTest, NonFiniteVertexFillsNothing) {
  const Polygon2 bad = {{{-1, 2}, {std::nan(""), 2}, {1, 4}}, {}};
  Mask mask(kGrid);
  FillPolygon(bad, 1, &mask);
  FillPolygonRoddick(bad, &mask);
  EXPECT_EQ(Count(mask), 0);
}

TEST(FillPolygonTest, OrPolygonSetsOnlyItsBit) {
  const Polygon2 square = {{{-1.1, 2.1}, {0.9, 2.1}, {0.9, 3.9}, {-1.1, 3.9}}, {}};
  LabelBits label(kGrid, 0x8);
  OrPolygon(square, 0x2, &label);
  int set = 0;
  for (int r = 0; r < kGrid.rows; ++r)
    for (int c = 0; c < kGrid.cols; ++c) {
      const bool inside = InPolygon(square, kGrid.CenterX(c), kGrid.CenterZ(r));
      EXPECT_EQ(label.at(r, c), inside ? 0xA : 0x8);
      set += inside;
    }
  EXPECT_EQ(set, 4 * 4);  // centres -0.75 .. 0.75 by 2.25 .. 3.75
}

// Random star-shaped (usually concave) polygons against the oracle.
TEST(FillPolygonTest, RandomStarsMatchOracle) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> radius(0.5, 4.0);
  const GridSpec spec{.x_min_m = -5, .z_min_m = -5, .resolution_m = 0.25, .rows = 40, .cols = 40};
  for (int trial = 0; trial < 50; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    Polygon2 star;
    const int n = 5 + trial % 11;
    for (int i = 0; i < n; ++i) {
      const double a = 2 * 3.141592653589793 * i / n;
      const double r = radius(rng);
      star.exterior.emplace_back(0.013 + r * std::cos(a), 0.029 + r * std::sin(a));
    }
    Mask mask(spec);
    FillPolygon(star, 1, &mask);
    EXPECT_EQ(Draw(mask), Draw(Oracle(star, spec)));
  }
}

// Stars around the grid's edges, from overlapping it to a few cells clear of
// it, some with a second ring elsewhere, possibly inside the grid while the
// first is not (an invalid polygon: the fill's even-odd rule over all rings
// fills it): the fill equals the even-odd oracle, also where the polygon is
// dismissed as wholly beside the grid.
TEST(FillPolygonTest, PolygonsBesideTheGridMatchTheEvenOddOracle) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0, 1);
  const GridSpec spec{.x_min_m = -5, .z_min_m = -5, .resolution_m = 0.25, .rows = 40, .cols = 44};
  auto star = [&](double cx, double cz, double r_max) {
    Ring ring;
    const int n = 5 + static_cast<int>(unit(rng) * 8);
    for (int i = 0; i < n; ++i) {
      const double a = 2 * 3.141592653589793 * i / n, r = r_max * (0.4 + 0.6 * unit(rng));
      ring.emplace_back(cx + r * std::cos(a), cz + r * std::sin(a));
    }
    return ring;
  };
  int filled = 0, empty = 0;
  for (int trial = 0; trial < 400; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    // A point on the grid's border, pushed out by -1 .. 1.5 m (up to 6 cells).
    const double t = unit(rng), out = 2.5 * unit(rng) - 1.0, r = 0.3 + unit(rng);
    double cx, cz;
    switch (trial % 4) {
      case 0: cx = -5 - out - r, cz = -5 + 10 * t; break;
      case 1: cx = 6 + out + r, cz = -5 + 10 * t; break;
      case 2: cx = -5 + 11 * t, cz = -5 - out - r; break;
      default: cx = -5 + 11 * t, cz = 5 + out + r; break;
    }
    Polygon2 polygon;
    polygon.exterior = star(cx, cz, r);
    if (trial % 3 == 0) polygon.holes.push_back(star(-5 + 11 * unit(rng), -5 + 10 * unit(rng), 0.8));
    Mask mask(spec);
    FillPolygon(polygon, 1, &mask);
    Mask oracle(spec, 0);
    for (int row = 0; row < spec.rows; ++row)
      for (int col = 0; col < spec.cols; ++col) {
        bool inside = InRing(polygon.exterior, spec.CenterX(col), spec.CenterZ(row));
        for (const Ring& h : polygon.holes) inside ^= InRing(h, spec.CenterX(col), spec.CenterZ(row));
        oracle.at(row, col) = inside;
      }
    ASSERT_EQ(Draw(mask), Draw(oracle));
    (Count(mask) > 0 ? filled : empty)++;
  }
  EXPECT_GT(filled, 100);
  EXPECT_GT(empty, 50);
}

// Random rings, self-crossing too (the fill and the oracle are both
// even-odd over every edge), whose vertices lie far beside the grid, just
// either side of its outer column centres, or over it: most of their edges
// lie wholly left or right of the grid, which the fill counts per row
// without computing their crossings, and some rows have no crossing over
// the grid at all. Equal to the oracle, cell for cell.
TEST(FillPolygonTest, RingsReachingFarBesideTheGridMatchTheEvenOddOracle) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(0, 1);
  const GridSpec spec{.x_min_m = -5, .z_min_m = -5, .resolution_m = 0.25, .rows = 40, .cols = 44};
  const double first = spec.CenterX(0), last = spec.CenterX(spec.cols - 1);
  const std::vector<double> beside_x = {-400,         -60,          first - 0.3, first - 1e-6,
                                        first - 1e-12, first + 1e-7, last - 1e-7, last + 1e-12,
                                        last + 1e-6,  last + 0.3,   75,          900};
  auto ring = [&](int n) {
    Ring r;
    for (int i = 0; i < n; ++i) {
      const double x = unit(rng) < 0.75 ? beside_x[static_cast<std::size_t>(unit(rng) * beside_x.size())]
                                         : -6 + 13 * unit(rng);
      r.emplace_back(x, -7 + 14 * unit(rng));
    }
    return r;
  };
  int full_rows = 0, filled = 0;
  for (int trial = 0; trial < 300; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    Polygon2 polygon;
    polygon.exterior = ring(3 + trial % 12);
    if (trial % 4 == 0) polygon.holes.push_back(ring(3 + trial % 5));
    Mask mask(spec);
    FillPolygon(polygon, 1, &mask);
    Mask oracle(spec, 0);
    for (int row = 0; row < spec.rows; ++row) {
      for (int col = 0; col < spec.cols; ++col) {
        bool inside = InRing(polygon.exterior, spec.CenterX(col), spec.CenterZ(row));
        for (const Ring& h : polygon.holes) inside ^= InRing(h, spec.CenterX(col), spec.CenterZ(row));
        oracle.at(row, col) = inside;
      }
      int set = 0;
      for (int col = 0; col < spec.cols; ++col) set += oracle.at(row, col);
      full_rows += set == spec.cols;
    }
    ASSERT_EQ(Draw(mask), Draw(oracle));
    filled += Count(mask) > 0;
  }
  EXPECT_GT(filled, 150);
  EXPECT_GT(full_rows, 300);  // rows inside from the left edge to the right one
}

// Reference-mode tests. Edges chosen axis-aligned or at 45 degrees in grid
// units, where every scan-conversion rule agrees: the cells filled are the
// lattice points (corners) inside or on the closed polygon.
bool InClosedConvex(const std::vector<std::array<int, 2>>& v, int x, int y) {
  int sign = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& a = v[i];
    const auto& b = v[(i + 1) % v.size()];
    const long cross =
        static_cast<long>(b[0] - a[0]) * (y - a[1]) - static_cast<long>(b[1] - a[1]) * (x - a[0]);
    if (cross == 0) continue;
    const int s = cross > 0 ? 1 : -1;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

Mask LatticeFill(const std::vector<std::array<int, 2>>& grid_vertices, const GridSpec& spec) {
  Mask mask(spec, 0);
  for (int r = 0; r < spec.rows; ++r)
    for (int c = 0; c < spec.cols; ++c) mask.at(r, c) = InClosedConvex(grid_vertices, c, r);
  return mask;
}

TEST(FillConvexPolyRoddickTest, VerticesRoundHalfToEven) {
  // kSmall has 1 m cells at x_min = z_min = 0, so grid units = metres.
  // 0.5 -> 0, 2.5 -> 2, 1.5 -> 2, 3.5 -> 4: banker's rounding; half away
  // from zero would give 1, 3, 2, 4.
  const GridSpec spec{.x_min_m = 0, .z_min_m = 0, .resolution_m = 1, .rows = 6, .cols = 6};
  const Ring rect = {{0.5, 1.5}, {2.5, 1.5}, {2.5, 3.5}, {0.5, 3.5}};
  Mask mask(spec);
  FillConvexPolyRoddick(rect, 1, &mask);
  EXPECT_EQ(Draw(mask), Draw(LatticeFill({{0, 2}, {2, 2}, {2, 4}, {0, 4}}, spec)));
}

TEST(FillConvexPolyRoddickTest, TriangleWithDiagonalEdge) {
  const GridSpec spec{.x_min_m = -2, .z_min_m = 1, .resolution_m = 0.25, .rows = 12, .cols = 12};
  // In grid units: (1, 1), (9, 1), (1, 9) after (p - [x_min, z_min]) / res.
  const Ring tri = {{-2 + 0.25, 1 + 0.25}, {-2 + 2.25, 1 + 0.26}, {-2 + 0.27, 1 + 2.24}};
  Mask mask(spec);
  FillConvexPolyRoddick(tri, 1, &mask);
  EXPECT_EQ(Draw(mask), Draw(LatticeFill({{1, 1}, {9, 1}, {1, 9}}, spec)));
}

TEST(FillConvexPolyRoddickTest, HoleClearsEarlierPolygonsOfTheLayer) {
  const GridSpec spec{.x_min_m = 0, .z_min_m = 0, .resolution_m = 1, .rows = 8, .cols = 8};
  Mask mask(spec);
  const Polygon2 first = {{{0, 0}, {7, 0}, {7, 3}, {0, 3}}, {}};
  const Polygon2 second = {{{3, 2}, {6, 2}, {6, 7}, {3, 7}}, {{{4, 1}, {5, 1}, {5, 5}, {4, 5}}}};
  FillPolygonRoddick(first, &mask);
  FillPolygonRoddick(second, &mask);
  Mask expected = LatticeFill({{0, 0}, {7, 0}, {7, 3}, {0, 3}}, spec);
  const Mask outer = LatticeFill({{3, 2}, {6, 2}, {6, 7}, {3, 7}}, spec);
  const Mask hole = LatticeFill({{4, 1}, {5, 1}, {5, 5}, {4, 5}}, spec);
  for (std::size_t i = 0; i < expected.size(); ++i)
    expected.data()[i] = hole.data()[i] ? 0 : (expected.data()[i] | outer.data()[i]);
  EXPECT_EQ(Draw(mask), Draw(expected));
  EXPECT_EQ(mask.at(1, 4), 0);  // set by `first`, cleared by `second`'s hole
}

TEST(FillConvexPolyRoddickTest, ConcaveUDiffersFromExactFill) {
  // A U opening towards far z (a bay between two arms): OpenCV's convex scan
  // fills across the bay.
  const GridSpec spec{.x_min_m = 0, .z_min_m = 0, .resolution_m = 1, .rows = 10, .cols = 10};
  const Polygon2 u = {{{1, 1}, {8, 1}, {8, 8}, {6, 8}, {6, 3}, {3, 3}, {3, 8}, {1, 8}}, {}};
  Mask exact(spec), compat(spec);
  FillPolygon(u, 1, &exact);
  FillPolygonRoddick(u, &compat);
  // Bay cells, whose centres (4.5 | 5.5, 4.5 .. 7.5) and corners (4 | 5,
  // 4 .. 7) lie strictly between the arms, are outside the U ...
  for (int r = 4; r <= 7; ++r)
    for (int c = 4; c <= 5; ++c) {
      EXPECT_EQ(exact.at(r, c), 0) << r << "," << c;
      EXPECT_EQ(compat.at(r, c), 1) << r << "," << c;  // ... but compat fills them
    }
  EXPECT_EQ(Draw(exact), Draw(Oracle(u, spec)));
}

}  // namespace
}  // namespace bev::raster
