#include "visibility/roddick_occlusion.h"

#include <cmath>
#include <vector>

#include "core/rounding.h"

namespace bev::visibility {

Mask RoddickOcclusionMask(const GridSpec& spec, std::span<const Eigen::Vector3f> points,
                          const geom::Rigid3& camera_from_points) {
  const double x1 = spec.x_min_m;
  const double ray_width = spec.resolution_m / spec.z_max_m();
  const double ray_offset = x1 / ray_width;
  const long num_rays = std::lround((spec.x_max_m() - x1) / ray_width);
  thread_local std::vector<double> max_depth;
  max_depth.assign(static_cast<std::size_t>(std::max(num_rays, 0L)), 0.0);

  const Eigen::Matrix3d rotation = camera_from_points.linear();
  const Eigen::Vector3d translation = camera_from_points.translation();
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d c = rotation * p.cast<double>() + translation;
    if (!(c.z() > 0)) continue;
    const double ray = RoundHalfEven(c.x() / c.z() / ray_width - ray_offset);
    if (!(ray > 0 && ray < static_cast<double>(num_rays))) continue;
    double& depth = max_depth[static_cast<std::size_t>(ray)];
    if (c.z() > depth) depth = c.z();
  }

  Mask occluded(spec, 1);
  for (int row = 0; row < spec.rows; ++row) {
    const double z = spec.CornerZ(row);
    std::uint8_t* out = occluded.row_data(row);
    for (int col = 0; col < spec.cols; ++col) {
      const double x = spec.CornerX(col);
      const double ray = RoundHalfEven(x / z / ray_width - ray_offset);
      if (!(ray >= 0 && ray < static_cast<double>(num_rays))) continue;  // stays occluded
      out[col] = max_depth[static_cast<std::size_t>(ray)] < z ? 1 : 0;
    }
  }
  return occluded;
}

}  // namespace bev::visibility
