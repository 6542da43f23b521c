#include "geom/bev_frame.h"

#include <Eigen/LU>

namespace bev::geom {

Affine2 Affine2::Inverse() const {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  m.topLeftCorner<2, 2>() = linear;
  m.topRightCorner<2, 1>() = translation;
  const Eigen::Matrix3d inv = m.inverse();
  Affine2 out;
  out.linear = inv.topLeftCorner<2, 2>();
  out.translation = inv.topRightCorner<2, 1>();
  return out;
}

Affine2 WorldFromBevAffine(const Rigid3& world_from_camera) {
  const Eigen::Matrix4d& m = world_from_camera.matrix();
  Affine2 out;
  // Rows x, y; columns x, z, translation (reference: tfm[[0, 1, 3]][:, [0, 2, 3]]).
  out.linear << m(0, 0), m(0, 2), m(1, 0), m(1, 2);
  out.translation << m(0, 3), m(1, 3);
  return out;
}

Affine2 BevFromWorldAffine(const Rigid3& world_from_camera) {
  return WorldFromBevAffine(world_from_camera).Inverse();
}

std::array<Eigen::Vector3d, 4> BoxFaceCorners(const Eigen::Vector3d& center,
                                              const Eigen::Matrix3d& parent_from_box_rotation,
                                              double length_m, double width_m, double height_m,
                                              BoxFace face) {
  const double hl = 0.5 * length_m;
  const double hw = 0.5 * width_m;
  const double hz = face == BoxFace::kBottom ? -0.5 * height_m : 0.5 * height_m;
  const std::array<Eigen::Vector3d, 4> in_box = {
      Eigen::Vector3d(hl, hw, hz), Eigen::Vector3d(hl, -hw, hz), Eigen::Vector3d(-hl, -hw, hz),
      Eigen::Vector3d(-hl, hw, hz)};
  std::array<Eigen::Vector3d, 4> out;
  for (int i = 0; i < 4; ++i) out[i] = center + parent_from_box_rotation * in_box[i];
  return out;
}

std::array<Point2, 4> BoxFootprint(const Eigen::Vector3d& center_world,
                                   const Eigen::Matrix3d& world_from_box_rotation, double length_m,
                                   double width_m, double height_m) {
  const auto corners = BoxFaceCorners(center_world, world_from_box_rotation, length_m, width_m,
                                      height_m, BoxFace::kBottom);
  std::array<Point2, 4> out;
  for (int i = 0; i < 4; ++i) out[i] = corners[i].head<2>();
  return out;
}

}  // namespace bev::geom
