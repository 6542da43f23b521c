#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "geom/pose.h"

namespace bev::dataset::argoverse {

// One camera of vehicle_calibration_info.json. Pinhole intrinsics in pixels;
// the distortion coefficients are kept but Argoverse images are used as is
// (the reference ignores them too).
struct CameraCalibration {
  std::string name;  // "ring_front_center" (the "image_raw_" prefix removed)
  double focal_length_x_px = 0;
  double focal_length_y_px = 0;
  double focal_center_x_px = 0;
  double focal_center_y_px = 0;
  double skew = 0;
  std::vector<double> distortion_coefficients;
  // vehicle_SE3_camera_: camera frame (x right, y down, z forward) -> egovehicle.
  geom::Rigid3 ego_from_camera = geom::Rigid3::Identity();

  // [[fx, skew, cx], [0, fy, cy], [0, 0, 1]].
  Eigen::Matrix3d Intrinsics() const;
};

struct VehicleCalibration {
  std::vector<CameraCalibration> cameras;  // in file order
  geom::Rigid3 ego_from_up_lidar = geom::Rigid3::Identity();
  geom::Rigid3 ego_from_down_lidar = geom::Rigid3::Identity();
  // The camera called `name` (without "image_raw_"), or nullptr.
  const CameraCalibration* Find(std::string_view name) const;
};

// Parses vehicle_calibration_info.json. Errors name the file, the record (the
// camera key, or "vehicle_SE3_up_lidar_") and the field.
VehicleCalibration ParseVehicleCalibration(std::string_view json_text,
                                           const std::filesystem::path& source);
VehicleCalibration ReadVehicleCalibration(const std::filesystem::path& path);

}  // namespace bev::dataset::argoverse
