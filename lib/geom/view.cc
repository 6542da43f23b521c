#include "geom/view.h"

#include <cmath>

namespace bev::geom {
namespace {

int CellCount(double min_m, double max_m, double resolution_m) {
  return static_cast<int>(std::llround((max_m - min_m) / resolution_m));
}

}  // namespace

std::string_view ViewFrameName(ViewFrame frame) {
  switch (frame) {
    case ViewFrame::kCamera:
      return "camera";
    case ViewFrame::kEgo:
      return "ego";
    case ViewFrame::kLidar:
      return "lidar";
  }
  return "camera";
}

int GroundGrid::nx() const { return CellCount(x_min_m, x_max_m, resolution_m); }
int GroundGrid::ny() const { return CellCount(y_min_m, y_max_m, resolution_m); }

GridSpec GroundGrid::AsGridSpec() const {
  GridSpec spec;
  spec.x_min_m = y_min_m;
  spec.z_min_m = x_min_m;
  spec.resolution_m = resolution_m;
  spec.rows = nx();
  spec.cols = ny();
  return spec;
}

View CameraView(const GridSpec& grid, const Rigid3& world_from_camera) {
  View view;
  view.frame = ViewFrame::kCamera;
  view.grid = grid;
  view.world_from_plane = WorldFromBevAffine(world_from_camera);
  view.world_from_view = world_from_camera;
  return view;
}

Rigid3 YawOnly(const Rigid3& world_from_frame) {
  const Eigen::Matrix3d& r = world_from_frame.linear();
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  Rigid3 pose = Rigid3::Identity();
  pose.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = world_from_frame.translation();
  return pose;
}

View GroundView(ViewFrame frame, const GroundGrid& grid, const Rigid3& world_from_frame) {
  View view;
  view.frame = frame;
  view.grid = grid.AsGridSpec();
  view.world_from_view = YawOnly(world_from_frame);
  const Eigen::Matrix2d rotation = view.world_from_view.linear().topLeftCorner<2, 2>();
  // Plane (x, z) = frame (y, x): swap into frame order, then rotate by yaw.
  Eigen::Matrix2d frame_from_plane;
  frame_from_plane << 0, 1, 1, 0;
  view.world_from_plane.linear = rotation * frame_from_plane;
  view.world_from_plane.translation = view.world_from_view.translation().head<2>();
  return view;
}

std::array<Point2, 4> WorldCorners(const View& view) {
  const GridSpec& g = view.grid;
  return {view.world_from_plane(Point2(g.x_min_m, g.z_min_m)),
          view.world_from_plane(Point2(g.x_max_m(), g.z_min_m)),
          view.world_from_plane(Point2(g.x_max_m(), g.z_max_m())),
          view.world_from_plane(Point2(g.x_min_m, g.z_max_m()))};
}

}  // namespace bev::geom
