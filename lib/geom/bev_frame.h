#pragma once

#include <Eigen/Core>
#include <array>

#include "geom/polygon.h"
#include "geom/pose.h"

namespace bev::geom {

// A 2-D affine map p -> linear * p + translation.
struct Affine2 {
  Eigen::Matrix2d linear = Eigen::Matrix2d::Identity();
  Eigen::Vector2d translation = Eigen::Vector2d::Zero();

  Point2 operator()(const Point2& p) const { return linear * p + translation; }
  Affine2 Inverse() const;
};

// The reference's camera-BEV map: the camera's BEV plane (camera x right, z
// forward, metres) -> world (x, y), taken from the 4x4 world_from_camera by
// keeping rows x, y and columns x, z, translation. Camera pitch and roll are
// NOT removed and height is dropped, exactly as the reference does, so a
// pitched camera's BEV plane is the pitched x-z plane projected on world x-y.
Affine2 WorldFromBevAffine(const Rigid3& world_from_camera);

// Its inverse, world (x, y) -> BEV (x, z). Computed as the inverse of the 3x3
// homogeneous matrix (the reference uses np.linalg.inv; results agree to the
// last few bits, which only matters for vertices exactly on a rounding tie).
Affine2 BevFromWorldAffine(const Rigid3& world_from_camera);

// Which face of a box a footprint takes.
enum class BoxFace { kBottom, kTop };

// The four corners of a box face in the box's parent frame (3-D), in the cyclic
// order (+l/2, +w/2), (+l/2, -w/2), (-l/2, -w/2), (-l/2, +w/2) of box (x, y):
// x along the length, y along the width, z up; kBottom at centre z - h/2,
// kTop at centre z + h/2. This is the Argoverse reference order for the top
// face; nuScenes' bottom_corners() visits the same cycle from another start.
std::array<Eigen::Vector3d, 4> BoxFaceCorners(const Eigen::Vector3d& center,
                                              const Eigen::Matrix3d& parent_from_box_rotation,
                                              double length_m, double width_m, double height_m,
                                              BoxFace face);

// The bottom face's corners in world (x, y): the box footprint the nuScenes
// reference draws, same order as BoxFaceCorners.
std::array<Point2, 4> BoxFootprint(const Eigen::Vector3d& center_world,
                                   const Eigen::Matrix3d& world_from_box_rotation, double length_m,
                                   double width_m, double height_m);

}  // namespace bev::geom
