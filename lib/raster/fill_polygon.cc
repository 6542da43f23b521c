#include "raster/fill_polygon.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "core/rounding.h"
#include "drawing/drawing.h"

namespace bev::raster {
namespace {

// The first index in [0, n] whose centre is >= value, from estimate =
// (value - min) / resolution - 0.5, where the centres pass it: 0 when
// ceil(estimate) <= 0 (or NaN), n when ceil(estimate) >= n, else that index
// corrected against the centres themselves, so that the result agrees with
// the predicate used for crossings bit for bit. The two early answers are
// tested on the estimate itself (ceil(e) > 0 iff e > 0, ceil(e) >= n iff
// e > n - 1): baseline x86-64 has no rounding instruction, and std::ceil
// was most of the cost of this function.
template <typename Centre>
int FirstCentreAtOrAfter(double estimate, int n, double value, Centre centre) {
  if (!(estimate > 0)) return 0;  // also NaN
  if (estimate > n - 1) return n;
  int index = static_cast<int>(estimate);
  index += index < estimate;  // rounded up, estimate > 0
  while (index > 0 && centre(index - 1) >= value) --index;
  while (index < n && centre(index) < value) ++index;
  return index;
}

// One axis's cell centres, min + (i + 0.5) * res for i in [0, n), as
// GridSpec::CenterX / CenterZ compute them. Held by value in the fill's loops,
// so that its fields stay in registers (through a GridSpec reference every
// Span stored could alias them, and each crossing reloaded and recomputed).
struct Centres {
  double min, res;
  int n;
  double first, last;  // centre(0), centre(n - 1)

  Centres(double min_m, double resolution_m, int count)
      : min(min_m), res(resolution_m), n(count), first(centre(0)), last(centre(count - 1)) {}
  double centre(int i) const { return min + (i + 0.5) * res; }

  // A value at or before the first centre gives 0, and one past the last
  // gives n, whatever the estimate's rounding (its corrections end there
  // too; with one centre, a value an ulp past it may round to the first
  // early answer, so that case is left to it): tested first, they spare the
  // division for the many vertices and crossings beside the grid.
  int FirstAtOrAfter(double value) const {
    if (value <= first) return 0;
    if (n > 1 && value > last) return n;
    return FirstCentreAtOrAfter((value - min) / res - 0.5, n, value,
                                [this](int i) { return centre(i); });
  }
};

Centres RowCentres(const GridSpec& spec) { return {spec.z_min_m, spec.resolution_m, spec.rows}; }
Centres ColCentres(const GridSpec& spec) { return {spec.x_min_m, spec.resolution_m, spec.cols}; }

// A ring edge that crosses scanlines: rows [row_begin, row_end), each at
// x = ax + (centre z - az) * dx_dz.
struct CrossingEdge {
  int row_begin, row_end;
  double ax, az, dx_dz;
};

// A ring edge wholly left of the first column's centre or right of the last
// one's: each of its crossings starts or ends a run at column 0 or at cols
// whatever its x, so its rows only count it (most edges of a large map
// polygon are beside the grid).
struct BesideEdge {
  int row_begin, row_end;
  bool right;
};

// Where an edge's crossings can lie: between its ends' x, give or take the
// rounding of ax + (z - az) * dx_dz (a few ulps of the operands; this margin
// is a billion times that).
double CrossingMargin(double ax, double bx) { return 1e-9 * (1 + std::abs(ax) + std::abs(bx)); }

void AddRingEdges(const geom::Ring& ring, const Centres rows, const Centres cols,
                  std::vector<CrossingEdge>* edges, std::vector<BesideEdge>* beside) {
  const std::size_t n = ring.size();
  if (n == 0) return;
  const double first_centre = cols.first, last_centre = cols.last;
  // Each vertex's first scanline at or after it, once: both its edges use it.
  const int first_row = rows.FirstAtOrAfter(ring[0].y());
  int row_a = first_row;
  for (std::size_t i = 0; i < n; ++i) {
    const geom::Point2& a = ring[i];
    const geom::Point2& b = ring[(i + 1) % n];
    const int row_b = i + 1 < n ? rows.FirstAtOrAfter(b.y()) : first_row;
    // Scanlines z with min <= z < max of the ends, i.e. (a.z <= z) != (b.z <= z);
    // none for a horizontal edge.
    const int row_begin = std::min(row_a, row_b), row_end = std::max(row_a, row_b);
    if (a.y() != b.y() && row_begin < row_end) {
      const double margin = CrossingMargin(a.x(), b.x());
      if (std::max(a.x(), b.x()) + margin <= first_centre)
        beside->push_back({row_begin, row_end, false});
      else if (std::min(a.x(), b.x()) - margin > last_centre)
        beside->push_back({row_begin, row_end, true});
      else
        edges->push_back({row_begin, row_end, a.x(), a.y(), (b.x() - a.x()) / (b.y() - a.y())});
    }
    row_a = row_b;
  }
}

bool AllFinite(const geom::Ring& ring) {
  return std::all_of(ring.begin(), ring.end(), [](const geom::Point2& p) { return p.allFinite(); });
}

bool AllFinite(const geom::Polygon2& polygon) {
  return AllFinite(polygon.exterior) &&
         std::all_of(polygon.holes.begin(), polygon.holes.end(),
                     [](const geom::Ring& h) { return AllFinite(h); });
}

}  // namespace

void PolygonSpans(const geom::Polygon2& polygon, const GridSpec& spec, std::vector<Span>* spans) {
  thread_local std::vector<CrossingEdge> edges;
  thread_local std::vector<BesideEdge> beside;
  thread_local std::vector<int> row_start, left_count, right_count;
  thread_local std::vector<double> xs;
  // A NaN vertex (bad data) has no inside; skipping it also keeps the
  // crossing count of every scanline even.
  if (!AllFinite(polygon)) return;
  // A polygon wholly a cell or more beyond the outer cell centres on one side
  // selects no cell: its crossings lie between its vertices (to within their
  // rounding), so every span would be empty. Map polygons beside a yawed
  // view's grid, which its world-aligned query window returns, end here.
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double x_lo = kInf, x_hi = -kInf, z_lo = kInf, z_hi = -kInf;
  auto extend = [&](const geom::Ring& ring) {
    for (const geom::Point2& p : ring) {
      x_lo = std::min(x_lo, p.x()), x_hi = std::max(x_hi, p.x());
      z_lo = std::min(z_lo, p.y()), z_hi = std::max(z_hi, p.y());
    }
  };
  extend(polygon.exterior);
  for (const geom::Ring& hole : polygon.holes) extend(hole);
  const Centres rows = RowCentres(spec), cols = ColCentres(spec);
  const double res = spec.resolution_m;
  if (x_hi < cols.first - res || x_lo > cols.last + res || z_hi < rows.first - res || z_lo > rows.last + res)
    return;
  edges.clear();
  beside.clear();
  AddRingEdges(polygon.exterior, rows, cols, &edges, &beside);
  for (const geom::Ring& hole : polygon.holes) AddRingEdges(hole, rows, cols, &edges, &beside);
  if (edges.empty() && beside.empty()) return;
  // Each row's crossings in a bucket (counts from the edges' row ranges, then
  // each edge writes its crossings in place), then each row's few sorted: a
  // global sort of (row, x) pairs dominated the cost on large map polygons.
  // Only the rows the polygon crosses: most map polygons span a few rows.
  int first_row = rows.n, last_row = -1;
  for (const CrossingEdge& e : edges) {
    first_row = std::min(first_row, e.row_begin);
    last_row = std::max(last_row, e.row_end - 1);
  }
  for (const BesideEdge& e : beside) {
    first_row = std::min(first_row, e.row_begin);
    last_row = std::max(last_row, e.row_end - 1);
  }
  const int num_rows = last_row - first_row + 1;
  // row_start[r + 1] += 1 for every row r an edge crosses, by differences;
  // the edges beside the grid likewise into their side's count.
  row_start.assign(static_cast<std::size_t>(num_rows) + 2, 0);
  left_count.assign(static_cast<std::size_t>(num_rows) + 1, 0);
  right_count.assign(static_cast<std::size_t>(num_rows) + 1, 0);
  for (const CrossingEdge& e : edges) {
    ++row_start[e.row_begin - first_row + 1];
    --row_start[e.row_end - first_row + 1];
  }
  for (const BesideEdge& e : beside) {
    std::vector<int>& count = e.right ? right_count : left_count;
    ++count[e.row_begin - first_row];
    --count[e.row_end - first_row];
  }
  for (int r = 1; r <= num_rows; ++r) row_start[r] += row_start[r - 1];  // crossings of row r - 1
  for (int r = 0; r < num_rows; ++r) row_start[r + 1] += row_start[r];  // their ends
  xs.resize(static_cast<std::size_t>(row_start[num_rows]));
  // Edge order within a row, as the crossings were listed before the sort.
  for (const CrossingEdge& e : edges)
    for (int row = e.row_begin; row < e.row_end; ++row)
      xs[row_start[row - first_row]++] = e.ax + (rows.centre(row) - e.az) * e.dx_dz;
  // row_start[r] now holds the end of row first_row + r; it begins where the
  // row before ends.
  int begin = 0, left = 0, right = 0;
  for (int r = 0; r < num_rows; ++r) {
    const int end = row_start[r];
    left += left_count[r];
    right += right_count[r];
    if (end - begin == 2) {  // most rows: std::sort's call costs more than the one swap
      if (xs[begin + 1] < xs[begin]) std::swap(xs[begin], xs[begin + 1]);
    } else {
      std::sort(xs.begin() + begin, xs.begin() + end);
    }
    // Every closed ring crosses a scanline an even number of times, so pairs
    // within one row are (enter, exit) by the even-odd rule. The row's
    // columns in order: `left` zeros, the sorted crossings', `right` cols.
    BEV_CHECK((left + (end - begin) + right) % 2 == 0);
    const int row = first_row + r;
    int open = left % 2 == 1 ? 0 : -1;  // a run's first column, waiting for its end
    for (int i = begin; i < end; ++i) {
      const int col = cols.FirstAtOrAfter(xs[i]);
      if (open < 0) {
        open = col;
      } else {
        if (open < col) spans->push_back({row, open, col});
        open = -1;
      }
    }
    if (open >= 0 && open < cols.n) spans->push_back({row, open, cols.n});  // right > 0: parity
    begin = end;
  }
}

void FillPolygon(const geom::Polygon2& polygon, std::uint8_t value, Mask* mask) {
  thread_local std::vector<Span> spans;
  spans.clear();
  PolygonSpans(polygon, mask->spec(), &spans);
  for (const Span& s : spans)
    std::fill(mask->row_data(s.row) + s.col_begin, mask->row_data(s.row) + s.col_end, value);
}

void OrPolygon(const geom::Polygon2& polygon, std::uint16_t bits, LabelBits* label) {
  thread_local std::vector<Span> spans;
  spans.clear();
  PolygonSpans(polygon, label->spec(), &spans);
  for (const Span& s : spans) {
    std::uint16_t* row = label->row_data(s.row);
    for (int col = s.col_begin; col < s.col_end; ++col) row[col] |= bits;
  }
}

void FillConvexPolyRoddick(const geom::Ring& ring, std::uint8_t value, Mask* mask) {
  if (ring.empty()) return;      // the reference returns early on an empty polygon
  if (!AllFinite(ring)) return;  // NaN has no grid cell (and no int32 value)
  const GridSpec& spec = mask->spec();
  std::vector<drawing::Point> points;
  points.reserve(ring.size());
  for (const geom::Point2& p : ring) {
    const double gx = RoundHalfEven((p.x() - spec.x_min_m) / spec.resolution_m);
    const double gy = RoundHalfEven((p.y() - spec.z_min_m) / spec.resolution_m);
    // np.astype(np.int32) of an out-of-range value is undefined; keep far
    // vertices far but representable (OpenCV clips to the image anyway).
    constexpr double kLimit = 1 << 24;
    points.push_back({static_cast<int>(std::clamp(gx, -kLimit, kLimit)),
                      static_cast<int>(std::clamp(gy, -kLimit, kLimit))});
  }
  // A polygon whose vertex box misses the grid sets no cell (the fill stays
  // inside its vertices' box); skipping it saves OpenCV walking edges of
  // 2^24 cells for a far or huge box.
  int min_x = points[0].x, max_x = points[0].x, min_y = points[0].y, max_y = points[0].y;
  for (const drawing::Point& p : points) {
    min_x = std::min(min_x, p.x);
    max_x = std::max(max_x, p.x);
    min_y = std::min(min_y, p.y);
    max_y = std::max(max_y, p.y);
  }
  if (max_x < 0 || max_y < 0 || min_x >= spec.cols || min_y >= spec.rows) return;
  drawing::FillConvexPoly({mask->data(), spec.rows, spec.cols, 1, static_cast<std::size_t>(spec.cols)},
                          points.data(), static_cast<int>(points.size()), {static_cast<double>(value)});
}

void FillPolygonRoddick(const geom::Polygon2& polygon, Mask* mask) {
  // Shapely's ring coords repeat the first vertex at the end, and the
  // reference hands them to OpenCV as they are; do the same.
  const auto closed = [](const geom::Ring& ring) {
    geom::Ring out = ring;
    if (!out.empty()) out.push_back(out.front());
    return out;
  };
  FillConvexPolyRoddick(closed(polygon.exterior), 1, mask);
  for (const geom::Ring& hole : polygon.holes) FillConvexPolyRoddick(closed(hole), 0, mask);
}

}  // namespace bev::raster
