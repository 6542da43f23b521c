#pragma once

#include <Eigen/Geometry>
#include <array>

namespace bev::geom {

// A rigid transform. Names read target_from_source:
// global_from_ego * ego_from_lidar == global_from_lidar.
using Rigid3 = Eigen::Isometry3d;

// From a quaternion stored [w, x, y, z] (nuScenes, Argoverse) and a translation.
// Eigen's constructor takes (w, x, y, z) too, but coeffs() is [x, y, z, w]:
// never copy the array in raw.
inline Rigid3 MakeRigid3(const std::array<double, 4>& wxyz, const Eigen::Vector3d& translation) {
  Rigid3 pose = Rigid3::Identity();
  pose.linear() =
      Eigen::Quaterniond(wxyz[0], wxyz[1], wxyz[2], wxyz[3]).normalized().toRotationMatrix();
  pose.translation() = translation;
  return pose;
}

// [w, x, y, z] of a rotation, with w >= 0.
inline std::array<double, 4> QuaternionWxyz(const Eigen::Matrix3d& rotation) {
  Eigen::Quaterniond q(rotation);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return {q.w(), q.x(), q.y(), q.z()};
}

}  // namespace bev::geom
