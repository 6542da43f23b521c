#pragma once

#include <Eigen/Core>
#include <span>

#include "core/grid.h"
#include "core/grid_spec.h"
#include "geom/pose.h"

namespace bev::visibility {

// The reference's occlusion mask (label-semantics.md, "Occlusion"), pixel for
// pixel: every point p (no height filter) goes to the camera frame as
// camera_from_points * p; each with z > 0 falls in angular bin
// ray = RoundHalfEven((x / z) / w - x_min / w), w = res / z_max, and bins with
// 0 < ray < num_rays (num_rays = round((x_max - x_min) / w), 10 000 for the
// default grid) keep their largest z; an empty bin has depth 0. A cell, taken
// at its lower CORNER (x, z), is occluded (1) when maxdepth[ray(x, z)] < z.
//
// Ambiguities resolved: the reference transforms float32 points in float32
// numpy arrays; we transform in double, which can move a point that lies
// within ~1e-7 of a bin edge to the next bin. A cell whose bin index falls
// outside [0, num_rays) (only possible on non-default grids, where numpy would
// wrap or fail) is occluded.
Mask RoddickOcclusionMask(const GridSpec& spec, std::span<const Eigen::Vector3f> points,
                          const geom::Rigid3& camera_from_points);

}  // namespace bev::visibility
