#pragma once

#include <string_view>

#include "core/grid_spec.h"
#include "geom/bev_frame.h"
#include "geom/pose.h"

namespace bev::geom {

// Where a label lies in the world (views-and-layers.md, "Frames").
enum class ViewFrame {
  kCamera,  // the camera's BEV plane: x right, z forward (the paper's)
  kEgo,     // the ego pose at the LiDAR keyframe: x forward, y left
  kLidar,   // the LiDAR sensor (nuScenes LIDAR_TOP: x right, y forward)
};
std::string_view ViewFrameName(ViewFrame frame);  // "camera" | "ego" | "lidar"

// An ego-centred grid [x_min, x_max) x [y_min, y_max) at resolution_m in its
// frame's x, y. Index [i, j]: i along x from x_min (nx of them), j along y
// from y_min; cell [i, j] covers [x_min + i r, x_min + (i+1) r) x [y_min + j r, ...).
struct GroundGrid {
  double x_min_m = -50.0;
  double x_max_m = 50.0;
  double y_min_m = -50.0;
  double y_max_m = 50.0;
  double resolution_m = 0.5;

  int nx() const;
  int ny() const;
  // The same cells as a GridSpec (row = i, col = j), so every raster and
  // visibility function works on it unchanged: GridSpec's x axis (columns) is
  // the frame's y, its z axis (rows) the frame's x.
  GridSpec AsGridSpec() const;
  friend bool operator==(const GroundGrid&, const GroundGrid&) = default;
};

// A view: the label's cells and the map from their plane to the world.
// `grid` is the GridSpec plane (x = columns, z = rows, metres) of the label;
// world (x, y) = world_from_plane(plane x, plane z).
struct View {
  ViewFrame frame = ViewFrame::kCamera;
  GridSpec grid;
  Affine2 world_from_plane;
  // The frame's pose in the world as the label uses it: the camera's full
  // pose, or for ego/lidar the yaw-only pose (roll and pitch dropped).
  Rigid3 world_from_view = Rigid3::Identity();
};

// A camera's BEV grid through the reference's camera-BEV affine
// (WorldFromBevAffine: pitch and roll kept, as the reference does).
View CameraView(const GridSpec& grid, const Rigid3& world_from_camera);

// An ego or lidar grid: world (x, y) -> frame (x, y) is the 2-D rigid map
// with the yaw of the frame's x axis, yaw = atan2(R[1,0], R[0,0]) of
// world_from_frame, at the frame origin's world x, y; roll and pitch ignored.
View GroundView(ViewFrame frame, const GroundGrid& grid, const Rigid3& world_from_frame);

// world_from_frame with its rotation replaced by the rotation about world z
// by the frame's yaw (as GroundView uses it); translation kept.
Rigid3 YawOnly(const Rigid3& world_from_frame);

// The view's four grid corners in world (x, y).
std::array<Point2, 4> WorldCorners(const View& view);

}  // namespace bev::geom
