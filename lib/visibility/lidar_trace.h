#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <vector>

#include "core/check.h"
#include "core/grid.h"
#include "core/grid_spec.h"
#include "geom/bev_frame.h"
#include "geom/pose.h"
#include "visibility/field_of_view.h"

namespace bev::visibility {

// A square horizontal grid in WORLD (x, y), axis-aligned, row-major:
// cell (r, c) covers x in [x_min + c*res, ...), y in [y_min + r*res, ...).
// 1 = observed by some LiDAR ray (crossed as free space, or holding a return).
struct ObservationGrid {
  double x_min_m = 0;
  double y_min_m = 0;
  double resolution_m = 0.25;
  int size = 0;  // cells per side
  // size x size cells; empty when only the sampled grids' cells were
  // classified (TraceOptions::sampled_grids): then `sampled` holds the result.
  std::vector<std::uint8_t> observed;
  // Per TraceOptions::sampled_grids, in order: ObservedMask of that grid.
  std::vector<Mask> sampled;

  // Observed at world (x, y); false outside the grid.
  bool ObservedAt(double x_m, double y_m) const {
    BEV_CHECK(observed.size() == static_cast<std::size_t>(size) * size);
    const double c = std::floor((x_m - x_min_m) / resolution_m);
    const double r = std::floor((y_m - y_min_m) / resolution_m);
    if (!(r >= 0 && r < size && c >= 0 && c < size)) return false;
    return observed[static_cast<std::size_t>(r) * size + static_cast<std::size_t>(c)] != 0;
  }
};

// One sweep as the tracer sees it: points in their own frame, the map to the
// world, and the sensor's optical centre in the points' frame.
struct SweepView {
  std::span<const Eigen::Vector3f> points;
  geom::Rigid3 world_from_points = geom::Rigid3::Identity();
  Eigen::Vector3d origin_in_points = Eigen::Vector3d::Zero();
};

// Which cells count as "the LiDAR could see the ground here" (TraceObservations).
enum class VisibilityRule {
  kShadow,       // every return: obstacle returns cast shadows, the rest is seen (default)
  kGroundTrace,  // only ground-band returns, ray-traced (the rule before; for comparison)
};

// An obstacle the sample's annotations know of (scene::Sample::boxes): its
// footprint in world (x, y), any vertex order, and its vertical extent. Under
// kShadow the ground it hides from the keyframe sensor stays unobserved.
struct ObstacleBox {
  std::array<Eigen::Vector2d, 4> footprint_world;
  double bottom_z_m = 0;
  double top_z_m = 0;
};

// A grid that will read the trace through ObservedMask with these arguments.
struct SampledGrid {
  GridSpec spec;
  geom::Affine2 world_from_bev;
  CellPoint point = CellPoint::kCenter;
  // The cells that will be read, one span per row of spec (not owned): only
  // they are sampled, the mask's other cells stay 0; empty: every cell. A
  // camera's field of view (FieldOfViewSpans) holds about 60 % of its grid.
  std::span<const ColumnSpan> cells_read;
};

// Which compilation of the trace's code runs (lidar_trace.cc). Both give the
// same bits; kBaseline is there for the test that holds them to it and for
// the benchmarks.
enum class TraceCode {
  kFastest,   // kShadow: AVX2 where the CPU has it (TraceHasAvx2Code); else the baseline
  kBaseline,  // x86-64's baseline instruction set (SSE2) on every CPU
};

// Whether TraceCode::kFastest runs the AVX2 code on this CPU.
bool TraceHasAvx2Code();

// kShadow with shadow_spread_bins > 0: how each azimuth bin's window of
// shadows (its own and its neighbours') is united. Both ways give the same
// bits; the data chooses (kByData), the others are there for the test that
// holds them to it and for the benchmarks.
enum class WindowUnion {
  kByData,        // kInStartOrder where most windows hold many intervals (real sweeps), else kEachWindow
  kEachWindow,    // each window's intervals sorted and merged
  kInStartOrder,  // the sweep's intervals sorted once, each joining the running union of its windows
};

struct TraceOptions {
  VisibilityRule rule = VisibilityRule::kShadow;
  TraceCode code = TraceCode::kFastest;
  WindowUnion window_union = WindowUnion::kByData;
  // The grid is centred on the first sweep's origin; 60 m covers the default
  // 50 m x 49 m camera grids of cameras mounted up to ~3 m from the LiDAR.
  double half_extent_m = 60.0;
  double resolution_m = 0.25;
  // kGroundTrace: only returns at most this high above the local ground are
  // traced (see TraceObservations).
  double max_height_above_ground_m = 0.7;
  // The local ground height is the lowest return within ground_radius_cells
  // coarse cells (of ground_cell_m) around a return: 5 x 5 cells of 4 m.
  double ground_cell_m = 4.0;
  int ground_radius_cells = 2;
  // One ray (kGroundTrace) or one shadow profile (kShadow) per azimuth bin of
  // at most this width: 1 mrad moves a ray by at most 6 cm at the grid's 60 m,
  // a quarter of a cell, and is finer than the horizontal step of the
  // datasets' LiDARs (2-6 mrad).
  double azimuth_bin_rad = 0.001;
  // kShadow: a return more than this above the local ground is an obstacle
  // (kerbs, ground noise and a few % of slope over the 20 m ground
  // neighbourhood stay below it).
  double obstacle_min_height_m = 0.5;
  // kShadow: an obstacle's top is taken this far (elevation) above its
  // return, since the next beam up passed over it somewhere within one beam
  // step: the step of nuScenes' HDL-32E (1.33 deg), an upper bound there and
  // more than that on Argoverse's 64 beams (the first ground return beyond
  // the obstacle then ends the shadow, see TraceObservations).
  double obstacle_top_margin_rad = 0.0233;
  // kShadow: an azimuth bin without returns takes the profile of the nearest
  // bin with returns at most this many bins away (bins are 0.5-1 mrad wide, so
  // 12 bins bridge the 5.8 mrad step of nuScenes' LiDAR from either side).
  int max_azimuth_fill_bins = 12;
  // kShadow: an obstacle's shadow also covers the azimuth bins this many bins
  // (0.5-1 mrad each) on either side of its own. The returns of one firing of
  // the beams need not share a bin: the synthetic LiDAR moves a box return
  // 2 mm into the box along the face normal (1.2 mrad of azimuth at 1.7 m,
  // 2.4 bins where they are 0.5 mrad), Argoverse's two lidars sit 2 mm apart,
  // a real spinning LiDAR fires its lasers one after another while it turns.
  // A bin holding only a column's lower returns (a car's side) would
  // otherwise see past the wall its upper returns hit, in radial stripes.
  // 4 bins (2-4 mrad) cover that and stay under the 5.8 mrad between
  // nuScenes' columns. 0: each bin alone (the rule before, labels.json
  // `visibility=shadow,objects-hit-observed`).
  int shadow_spread_bins = 4;
  // kShadow: returns within this of their sweep's origin, horizontally,
  // are not used: they come off the ego vehicle itself. A real nuScenes sweep
  // holds thousands from the car's roof and the LiDAR's mount (in the
  // fixtures' a quarter of the sweep, 0.45 m out, 1.4-1.8 m above the
  // ground), whose shadows hid most of the ground within a few metres of the
  // car; the devkit drops points within 1 m too when it aggregates sweeps
  // (remove_close). Argoverse's sweeps come without them (none within 2.3 m).
  double ego_return_radius_m = 1.0;
  // kShadow: a ground return ends an obstacle's shadow only this far or more
  // beyond the obstacle's nearest return, so that the recessed lower part of
  // a car (sills, tyres) does not cut the shadow at its own face.
  double shadow_clip_gap_m = 1.0;
  // kShadow: annotated obstacles of the keyframe (sweeps[0]); not owned. The
  // caller sets them per sample.
  std::span<const ObstacleBox> keyframe_boxes;
  // The grids that will read the trace: ObservationGrid::sampled holds
  // ObservedMask of each. kShadow: when they hold at most a quarter of the
  // trace's cells, only the cells they read are classified (a 200 x 200 ego
  // grid at 0.5 m reads 40 k of the 330 k cells of its 143 m trace grid),
  // straight into those masks, and ObservationGrid::observed stays empty;
  // else every cell is. The masks are the same either way. Not owned.
  std::span<const SampledGrid> sampled_grids;
  // kShadow, when every cell is classified (see sampled_grids): only the
  // cells of each row between the first and last that sampled_grids read
  // (a camera rig's six grids leave about a third of the 120 m trace unread);
  // ObservationGrid::observed is then 0 elsewhere. The masks are the same
  // either way.
  bool classify_only_sampled_rows = false;
};

struct TraceStats {
  int num_points = 0;  // returns seen
  int num_traced = 0;  // kGroundTrace: returns within the ground band; kShadow: returns in the grid
  int num_rays = 0;    // kGroundTrace: rays walked; kShadow: obstacle returns (shadow casters)
};

// Which BEV cells could the LiDAR see the GROUND in? One world-aligned grid
// per sample, shared by its cameras. Every return is moved to the world frame;
// the local ground height at a return is the lowest return in the coarse
// cells (ground_cell_m) within ground_radius_cells of its own (a 20 m square
// by default, so that the ground beside a vehicle's shadow counts for the
// shadow). Returns outside the grid are not used (their ground is unknown).
//
// kShadow (default). Per sweep, returns (but those within ego_return_radius_m
// of the sweep's origin) are binned by azimuth around the sweep's origin
// (azimuth_bin_rad). A return more than obstacle_min_height_m
// above its ground is an obstacle: it hides the ground along its bin from its
// own horizontal range d out to where the sight line from the sensor over the
// obstacle's top meets the ground, the top taken obstacle_top_margin_rad of
// elevation above the return (infinitely far when that line does not descend:
// walls and anything as high as the sensor), but no farther than the first
// ground return of the bin beyond d (a beam that reached the ground there
// passed over the obstacle). A bin holding returns then takes the union of
// its shadows and those of the bins within shadow_spread_bins on either side
// (one firing's returns need not share a bin). Every other cell of a bin
// holding returns is observed, out to the grid edge: the bin's beams would have hit anything
// tall enough to hide it, so open ground between rings and beyond the last
// return (low beams hit it at grazing angles or not at all) counts as seen.
// A bin without returns (between the LiDAR's azimuth steps, or where no beam
// returned, "sky") takes the profile of the nearest bin with returns within
// max_azimuth_fill_bins on either side, so sparse or missing returns make no
// radial stripes; farther from any return a cell stays unobserved. A cell is
// classified at its centre, by the bin and range of that centre.
// Multi-sweep: visibility is the keyframe's (sweeps[0]). A cell is observed
// when the keyframe observes it, or when an earlier sweep (sweeps[1..],
// through its own pose and origin) observes it and the keyframe does not
// hide it: cells in the keyframe returns' shadows, and in the shadows of
// keyframe_boxes cast from the keyframe sensor (the ground under a box and
// the ground point of every sight line through it: the hull of its footprint
// and its top face projected from the sensor onto the box's bottom plane,
// evaluated along each azimuth bin's centre ray) stay unobserved whatever
// earlier sweeps saw. Accumulation only adds cells.
//
// kGroundTrace. Only returns at most max_height_above_ground_m above their
// ground are traced: ground hits and the lower parts of objects and walls.
// Each traced return is a 2-D ray from its sweep's origin (projected on world
// x, y) to the return; the cells it crosses (2-D Amanatides & Woo) are
// observed free space and the return's cell is observed. Rays are walked once
// per azimuth bin (azimuth_bin_rad) around each sweep's origin, to the bin's
// farthest traced return; the bin's nearer returns mark their own cells,
// their rays lying within the bin's width of the walked one. A ray that
// passes over a car roof to a building is not traced (its return is high),
// so the ground hidden behind the car stays unobserved; the car's own lower
// sides are observed. Cells beyond a bin's last ground-band return are
// unobserved, so open ground between far rings is lost. Sweeps are OR-ed.
//
// Limitations: on a slope the band is measured from the lowest return of the
// neighbourhood (a 3 % slope over 10 m uses 0.3 m of the band); a spurious
// return far below the ground lowers the local ground around it; a shadow
// wider than the neighbourhood takes its lowest object return as ground.
// kShadow assumes obstacles stand on the ground: an overhang (a sign, a
// canopy) hides the ground behind it up to the first ground return beyond it.
// Cost: O(points + cells) per sweep (kShadow classifies every cell, or every
// cell of sampled_grids, once per sweep it is still undecided for), O(points + bins x cells per ray) for
// kGroundTrace.
ObservationGrid TraceObservations(std::span<const SweepView> sweeps, const TraceOptions& options,
                                  TraceStats* stats = nullptr);

// Calls visit(row, col) for the cells of a `size` x `size` grid (unit cells,
// coordinates in cells) crossed by the segment from `from` to `to`, in order,
// `from`'s cell first and `to`'s last, stopping where the segment leaves the
// grid; nothing when `from` is outside or `to` is NaN. 2-D Amanatides & Woo;
// at an exact corner it steps in x first.
template <typename Visit>
void TraceRay(double from_x, double from_y, double to_x, double to_y, int size, Visit&& visit);

// 1 where the camera BEV cell's point (centre or lower corner), mapped to the
// world through world_from_bev, is observed in `grid`.
Mask ObservedMask(const ObservationGrid& grid, const GridSpec& spec,
                  const geom::Affine2& world_from_bev, CellPoint point);

// One row of ForEachSampledGridCell's walk: its first cell's point in
// `grid` cells, where the row starts in the sampled grid (row-major), and the
// columns [begin, end) it visits.
struct SampledRowWalk {
  double gx, gy;
  std::size_t row_start;
  int begin, end;
};

// The default of ForEachSampledGridCell's four-row step: the four rows' cells
// interleaved, column by column.
struct InterleaveFourRows {
  template <typename Visit>
  void operator()(std::array<SampledRowWalk, 4>& rows, double dgx, double dgy, Visit& visit) const {
    int lo = rows[0].begin, hi = rows[0].end;
    for (const SampledRowWalk& r : rows) lo = std::min(lo, r.begin), hi = std::max(hi, r.end);
    for (int col = 0; col < lo; ++col)
      for (SampledRowWalk& r : rows) r.gx += dgx, r.gy += dgy;
    for (int col = lo; col < hi; ++col)
      for (SampledRowWalk& r : rows) {
        if (col >= r.begin && col < r.end) visit(r.row_start + col, static_cast<int>(r.gx), static_cast<int>(r.gy));
        r.gx += dgx, r.gy += dgy;
      }
  }
};

// Calls visit(index, col, row) for every cell of `spec` (row-major index)
// whose point (centre or lower corner), mapped to the world through
// world_from_bev, lies in `grid`: (col, row) = the cell of `grid` it falls in.
// ObservedMask's walk, shared with the trace (sampled_grids) so both pick the
// same cells. Only the columns of cells_read[row] (every column when empty)
// are visited; the running sums still take every column's addition. Row by
// row, but up to four consecutive rows lying wholly inside are walked
// together by four_rows(rows, dgx, dgy, visit), which must visit what
// walking each row alone would: from r.gx, r.gy, add dgx, dgy per column,
// visit (int) of each sum for the columns in [r.begin, r.end), in order.
template <typename Visit, typename FourRows = InterleaveFourRows>
void ForEachSampledGridCell(const ObservationGrid& grid, const GridSpec& spec,
                            const geom::Affine2& world_from_bev, CellPoint point,
                            std::span<const ColumnSpan> cells_read, Visit&& visit, FourRows&& four_rows = {}) {
  BEV_CHECK(cells_read.empty() || cells_read.size() == static_cast<std::size_t>(spec.rows));
  const double offset = point == CellPoint::kCenter ? 0.5 : 0.0;
  const Eigen::Vector2d step_col = world_from_bev.linear.col(0) * spec.resolution_m;
  const double inv_res = 1.0 / grid.resolution_m;
  const double dgx = step_col.x() * inv_res;
  const double dgy = step_col.y() * inv_res;
  // A row is walked incrementally in world coordinates (grid cells) from its
  // first cell.
  auto start_row = [&](int row) {
    const double z = spec.z_min_m + (row + offset) * spec.resolution_m;
    const double x0 = spec.x_min_m + offset * spec.resolution_m;
    const Eigen::Vector2d w = world_from_bev(geom::Point2(x0, z));
    const ColumnSpan span = cells_read.empty() ? ColumnSpan{0, spec.cols} : cells_read[row];
    return SampledRowWalk{(w.x() - grid.x_min_m) * inv_res, (w.y() - grid.y_min_m) * inv_res,
                          static_cast<std::size_t>(row) * spec.cols, std::max(span.begin, 0),
                          std::min(span.end, spec.cols)};
  };
  // A row whose ends lie inside, with a margin, lies inside: the running
  // sums are monotone, and drift from gx + col * dgx by under one rounding
  // (size * 2^-53) per addition. Then no test per cell.
  const double size = grid.size;
  const double margin = (spec.cols + 4.0) * size * 0x1p-52;
  const double last = spec.cols - 1.0;
  auto wholly_inside = [&](const SampledRowWalk& r) {
    const double end_x = r.gx + last * dgx, end_y = r.gy + last * dgy;
    return std::min(r.gx, end_x) >= margin && std::max(r.gx, end_x) < size - margin &&
           std::min(r.gy, end_y) >= margin && std::max(r.gy, end_y) < size - margin;
  };
  // Each row's running sums are one chain of dependent additions, bound by
  // their latency: four rows side by side are four chains the CPU overlaps.
  // Each row still takes the same additions in the same order.
  std::array<SampledRowWalk, 4> together;
  int num_together = 0;
  auto walk_together = [&] {
    if (num_together == 4) {
      four_rows(together, dgx, dgy, visit);
    } else {
      for (int k = 0; k < num_together; ++k) {
        SampledRowWalk& r = together[k];
        int col = 0;
        for (; col < r.begin; ++col) r.gx += dgx, r.gy += dgy;
        for (; col < r.end; ++col, r.gx += dgx, r.gy += dgy)
          visit(r.row_start + col, static_cast<int>(r.gx), static_cast<int>(r.gy));
      }
    }
    num_together = 0;
  };
  for (int row = 0; row < spec.rows; ++row) {
    SampledRowWalk r = start_row(row);
    if (r.begin >= r.end) continue;  // nothing read in this row
    if (wholly_inside(r)) {
      together[num_together++] = r;
      if (num_together == 4) walk_together();
      continue;
    }
    walk_together();
    int col = 0;
    for (; col < r.begin; ++col) r.gx += dgx, r.gy += dgy;
    for (; col < r.end; ++col, r.gx += dgx, r.gy += dgy) {
      if (!(r.gx >= 0 && r.gx < grid.size && r.gy >= 0 && r.gy < grid.size)) continue;
      visit(r.row_start + col, static_cast<int>(r.gx), static_cast<int>(r.gy));
    }
  }
  walk_together();
}

// The same walk as visit(index, cell): cell = the index in grid.observed.
template <typename Visit>
void ForEachSampledCell(const ObservationGrid& grid, const GridSpec& spec,
                        const geom::Affine2& world_from_bev, CellPoint point,
                        std::span<const ColumnSpan> cells_read, Visit&& visit) {
  const std::size_t size = static_cast<std::size_t>(grid.size);
  ForEachSampledGridCell(grid, spec, world_from_bev, point, cells_read,
                         [&visit, size](std::size_t index, int col, int row) {
                           visit(index, static_cast<std::size_t>(row) * size +
                                            static_cast<std::size_t>(col));
                         });
}

template <typename Visit>
void TraceRay(double from_x, double from_y, double to_x, double to_y, int size, Visit&& visit) {
  int col = static_cast<int>(std::floor(from_x));
  int row = static_cast<int>(std::floor(from_y));
  if (!(from_x >= 0 && from_x < size && from_y >= 0 && from_y < size)) return;
  if (std::isnan(to_x) || std::isnan(to_y)) return;
  // The walk stops at the grid edge, so a far (or infinite) end only needs a
  // cell count that fits an int.
  const double kFar = 4.0 * size + 4;
  const int end_col = static_cast<int>(std::floor(std::clamp(to_x, -kFar, kFar)));
  const int end_row = static_cast<int>(std::floor(std::clamp(to_y, -kFar, kFar)));
  const double dx = to_x - from_x;
  const double dy = to_y - from_y;
  const int step_col = dx > 0 ? 1 : -1;
  const int step_row = dy > 0 ? 1 : -1;
  constexpr double kInf = 1e300;
  // Parameter t in [0, 1] along the segment at the next vertical / horizontal
  // cell border, and its increment per cell.
  const double t_delta_x = dx != 0 ? std::abs(1.0 / dx) : kInf;
  const double t_delta_y = dy != 0 ? std::abs(1.0 / dy) : kInf;
  double t_max_x = dx != 0 ? ((dx > 0 ? col + 1 - from_x : from_x - col) * t_delta_x) : kInf;
  double t_max_y = dy != 0 ? ((dy > 0 ? row + 1 - from_y : from_y - row) * t_delta_y) : kInf;
  // The segment crosses exactly |d col| + |d row| borders.
  int steps = std::abs(end_col - col) + std::abs(end_row - row);
  while (true) {
    if (row < 0 || row >= size || col < 0 || col >= size) return;
    visit(row, col);
    if (steps-- == 0) return;
    if (t_max_x <= t_max_y) {
      col += step_col;
      t_max_x += t_delta_x;
    } else {
      row += step_row;
      t_max_y += t_delta_y;
    }
  }
}

}  // namespace bev::visibility
