#include "visibility/lidar_trace.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"

namespace bev::visibility {
namespace {

// Lowest world z per coarse cell, then the minimum over the (2k+1)^2 block
// around each cell, so that a cell with no ground return (the shadow behind a
// car or a bus) still takes the ground of its neighbours.
class GroundHeight {
 public:
  // Cells of cell_m from (0, 0) to extent_m on both axes.
  GroundHeight(double extent_m, double cell_m, int radius)
      : inv_cell_(static_cast<float>(1.0 / cell_m)),
        radius_(radius),
        size_(std::max(1, static_cast<int>(std::ceil(extent_m / cell_m)))),
        lowest_(static_cast<std::size_t>(size_) * size_, kNone) {}

  void Add(float x, float y, float z) {
    const int i = Index(x, y);
    if (i >= 0) lowest_[i] = std::min(lowest_[i], z);
  }

  void Finish() {
    std::vector<float> blurred(lowest_.size(), kNone);
    for (int r = 0; r < size_; ++r)
      for (int c = 0; c < size_; ++c) {
        float m = kNone;
        for (int rr = std::max(0, r - radius_); rr <= std::min(size_ - 1, r + radius_); ++rr)
          for (int cc = std::max(0, c - radius_); cc <= std::min(size_ - 1, c + radius_); ++cc)
            m = std::min(m, lowest_[rr * size_ + cc]);
        blurred[r * size_ + c] = m;
      }
    lowest_.swap(blurred);
  }

  // The ground under (x, y); +inf outside the grid (such returns are not traced).
  float At(float x, float y) const {
    const int i = Index(x, y);
    return i >= 0 ? lowest_[i] : kNone;
  }

 private:
  static constexpr float kNone = std::numeric_limits<float>::infinity();
  // A multiply, not a divide: this runs twice per return.
  int Index(float x, float y) const {
    const float c = x * inv_cell_;
    const float r = y * inv_cell_;
    if (!(r >= 0 && r < size_ && c >= 0 && c < size_)) return -1;  // also NaN
    return static_cast<int>(r) * size_ + static_cast<int>(c);
  }
  float inv_cell_;
  int radius_;
  int size_;
  std::vector<float> lowest_;
};

// Bins of the horizontal direction (dx, dy) at most `bin_rad` wide. The
// "diamond angle" (|dy| / (|dx| + |dy|) per quadrant) is monotonic in the true
// angle and needs no atan2; it is at most twice as coarse as the angle (at
// 45 degrees), hence 2 / bin_rad bins per quadrant.
class AzimuthBins {
 public:
  explicit AzimuthBins(double bin_rad)
      : per_quadrant_(std::max(1, static_cast<int>(std::ceil(2.0 / bin_rad)))) {}
  int count() const { return 4 * per_quadrant_; }
  int Of(float dx, float dy) const {
    const float ax = std::abs(dx), ay = std::abs(dy);
    const float sum = ax + ay;
    // Position within the quadrant, 0 on the quadrant's first axis.
    const bool odd = (dx >= 0) != (dy >= 0);
    const float t = sum > 0 ? (odd ? ax : ay) / sum : 0.0f;
    const int quadrant = dy >= 0 ? (dx >= 0 ? 0 : 1) : (dx < 0 ? 2 : 3);
    const int in_quadrant = std::min(per_quadrant_ - 1, static_cast<int>(t * per_quadrant_));
    return quadrant * per_quadrant_ + in_quadrant;
  }

 private:
  int per_quadrant_;
};

// The farthest traced return of an azimuth bin.
struct FarthestReturn {
  float distance2 = -1;  // squared, in cells; < 0: none yet
  std::uint32_t point = 0;  // into the world points
};

}  // namespace

ObservationGrid TraceObservations(std::span<const SweepView> sweeps, const TraceOptions& options,
                                  TraceStats* stats) {
  BEV_CHECK(options.resolution_m > 0 && options.half_extent_m > 0 && options.ground_cell_m > 0 &&
            options.ground_radius_cells >= 0);
  ObservationGrid grid;
  grid.resolution_m = options.resolution_m;
  grid.size = static_cast<int>(std::ceil(2 * options.half_extent_m / options.resolution_m));
  grid.observed.assign(static_cast<std::size_t>(grid.size) * grid.size, 0);
  if (sweeps.empty()) return grid;
  const Eigen::Vector3d centre = sweeps[0].world_from_points * sweeps[0].origin_in_points;
  grid.x_min_m = centre.x() - 0.5 * grid.size * grid.resolution_m;
  grid.y_min_m = centre.y() - 0.5 * grid.size * grid.resolution_m;
  const double extent_m = grid.size * grid.resolution_m;

  // Points in the world frame once, as floats (the grid is 120 m wide, so
  // float keeps ~10 um); coordinates relative to the grid's lower corner.
  std::size_t total = 0;
  for (const SweepView& s : sweeps) total += s.points.size();
  thread_local std::vector<Eigen::Vector3f> world;
  world.resize(total);
  GroundHeight ground(extent_m, options.ground_cell_m, options.ground_radius_cells);
  std::size_t k = 0;
  for (const SweepView& s : sweeps) {
    Eigen::Isometry3d grid_from_points = s.world_from_points;
    grid_from_points.translation() -= Eigen::Vector3d(grid.x_min_m, grid.y_min_m, 0);
    const Eigen::Matrix3f rotation = grid_from_points.linear().cast<float>();
    const Eigen::Vector3f translation = grid_from_points.translation().cast<float>();
    for (const Eigen::Vector3f& p : s.points) {
      const Eigen::Vector3f w = rotation * p + translation;
      world[k++] = w;
      ground.Add(w.x(), w.y(), w.z());
    }
  }
  ground.Finish();

  const double inv_res = 1.0 / grid.resolution_m;
  std::uint8_t* observed = grid.observed.data();
  const int size = grid.size;
  const AzimuthBins bins(options.azimuth_bin_rad);
  thread_local std::vector<FarthestReturn> farthest;
  const float max_height = static_cast<float>(options.max_height_above_ground_m);
  constexpr float kNoGround = std::numeric_limits<float>::infinity();
  int num_traced = 0;
  int num_rays = 0;
  k = 0;
  for (const SweepView& s : sweeps) {
    const Eigen::Vector3d origin = s.world_from_points * s.origin_in_points;
    const double ox = (origin.x() - grid.x_min_m) * inv_res;
    const double oy = (origin.y() - grid.y_min_m) * inv_res;
    farthest.assign(bins.count(), FarthestReturn{});
    const float fox = static_cast<float>(ox), foy = static_cast<float>(oy);
    const float inv_res_f = static_cast<float>(inv_res);
    for (std::size_t i = 0; i < s.points.size(); ++i, ++k) {
      const Eigen::Vector3f& w = world[k];
      // Returns outside the grid have no ground estimate; their height is unknown.
      const float ground_z = ground.At(w.x(), w.y());
      if (!(ground_z != kNoGround && w.z() - ground_z <= max_height)) continue;
      ++num_traced;
      const float px = w.x() * inv_res_f;
      const float py = w.y() * inv_res_f;
      // The return's own cell; px, py >= 0 since it has a ground.
      const int col = std::min(static_cast<int>(px), size - 1);
      const int row = std::min(static_cast<int>(py), size - 1);
      observed[static_cast<std::size_t>(row) * size + col] = 1;
      const float dx = px - fox;
      const float dy = py - foy;
      FarthestReturn& f = farthest[bins.Of(dx, dy)];
      const float d2 = dx * dx + dy * dy;
      if (d2 > f.distance2) f = {d2, static_cast<std::uint32_t>(k)};
    }
    for (const FarthestReturn& f : farthest) {
      if (f.distance2 < 0) continue;
      ++num_rays;
      const Eigen::Vector3f& end = world[f.point];
      TraceRay(ox, oy, end.x() * inv_res, end.y() * inv_res, size, [observed, size](int row, int col) {
        observed[static_cast<std::size_t>(row) * size + col] = 1;
      });
    }
  }
  if (stats != nullptr) {
    stats->num_points = static_cast<int>(total);
    stats->num_traced = num_traced;
    stats->num_rays = num_rays;
  }
  return grid;
}

Mask ObservedMask(const ObservationGrid& grid, const GridSpec& spec,
                  const geom::Affine2& world_from_bev, CellPoint point) {
  Mask mask(spec, 0);
  const double offset = point == CellPoint::kCenter ? 0.5 : 0.0;
  const Eigen::Vector2d step_col = world_from_bev.linear.col(0) * spec.resolution_m;
  const double inv_res = 1.0 / grid.resolution_m;
  for (int row = 0; row < spec.rows; ++row) {
    const double z = spec.z_min_m + (row + offset) * spec.resolution_m;
    const double x0 = spec.x_min_m + offset * spec.resolution_m;
    // Walk the row incrementally in world coordinates (grid cells).
    Eigen::Vector2d w = world_from_bev(geom::Point2(x0, z));
    double gx = (w.x() - grid.x_min_m) * inv_res;
    double gy = (w.y() - grid.y_min_m) * inv_res;
    const double dgx = step_col.x() * inv_res;
    const double dgy = step_col.y() * inv_res;
    std::uint8_t* out = mask.row_data(row);
    for (int col = 0; col < spec.cols; ++col, gx += dgx, gy += dgy) {
      if (!(gx >= 0 && gx < grid.size && gy >= 0 && gy < grid.size)) continue;
      out[col] =
          grid.observed[static_cast<std::size_t>(gy) * grid.size + static_cast<std::size_t>(gx)];
    }
  }
  return mask;
}

}  // namespace bev::visibility
