#include "dataset/argoverse/calibration.h"

#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/json_fields.h"
#include "scene/validate.h"

namespace bev::dataset::argoverse {
namespace {

using internal::Where;
using nlohmann::json;

constexpr std::string_view kCameraKeyPrefix = "image_raw_";

// {"rotation": {"coefficients": [w, x, y, z]}, "translation": [x, y, z]}
geom::Rigid3 ParseSe3(const json& value, const Where& where) {
  const json& rotation = internal::Require(value, "rotation", where);
  const std::vector<double> q = internal::RequireNumbers(rotation, "coefficients", 4, where);
  const std::vector<double> t = internal::RequireNumbers(value, "translation", 3, where);
  const scene::ValueSource source{where.file, where.record};
  scene::ValidatedQuaternion({q[0], q[1], q[2], q[3]}, source, "coefficients");
  scene::ValidateTranslation(t.data(), 3, source, "translation");
  // MakeRigid3 normalises, as before the check: the labels keep their bytes.
  return geom::MakeRigid3({q[0], q[1], q[2], q[3]}, Eigen::Vector3d(t[0], t[1], t[2]));
}

}  // namespace

Eigen::Matrix3d CameraCalibration::Intrinsics() const {
  Eigen::Matrix3d k;
  k << focal_length_x_px, skew, focal_center_x_px, 0, focal_length_y_px, focal_center_y_px, 0, 0, 1;
  return k;
}

const CameraCalibration* VehicleCalibration::Find(std::string_view name) const {
  for (const CameraCalibration& camera : cameras)
    if (camera.name == name) return &camera;
  return nullptr;
}

VehicleCalibration ParseVehicleCalibration(std::string_view json_text,
                                           const std::filesystem::path& source) {
  const json root = internal::ParseJson(json_text, source);
  const Where top{source, ""};
  VehicleCalibration calibration;
  const json& cameras = internal::Require(root, "camera_data_", top);
  if (!cameras.is_array()) throw InputError(source, "", "camera_data_", "expected a list");
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    const json& entry = cameras[i];
    const std::string key = internal::RequireString(entry, "key", Where{source, std::to_string(i)});
    const Where where{source, key};
    if (key.rfind(kCameraKeyPrefix, 0) != 0)
      throw InputError(source, key, "key", "expected 'image_raw_<camera>'");
    const json& value = internal::Require(entry, "value", where);
    CameraCalibration camera;
    camera.name = key.substr(kCameraKeyPrefix.size());
    camera.focal_length_x_px = internal::RequireNumber(value, "focal_length_x_px_", where);
    camera.focal_length_y_px = internal::RequireNumber(value, "focal_length_y_px_", where);
    camera.focal_center_x_px = internal::RequireNumber(value, "focal_center_x_px_", where);
    camera.focal_center_y_px = internal::RequireNumber(value, "focal_center_y_px_", where);
    camera.skew = internal::RequireNumber(value, "skew_", where);
    if (!IsPlainFileName(camera.name))
      throw InputError(source, key, "key", "the camera name must be a plain folder name");
    scene::ValidateFocalLength(camera.focal_length_x_px, {source, key}, "focal_length_x_px_");
    scene::ValidateFocalLength(camera.focal_length_y_px, {source, key}, "focal_length_y_px_");
    if (const auto it = value.find("distortion_coefficients_"); it != value.end()) {
      if (!it->is_array()) throw InputError(source, key, "distortion_coefficients_", "expected a list");
      for (const json& d : *it) {
        if (!d.is_number())
          throw InputError(source, key, "distortion_coefficients_", "expected numbers");
        camera.distortion_coefficients.push_back(d.get<double>());
      }
    }
    camera.ego_from_camera = ParseSe3(internal::Require(value, "vehicle_SE3_camera_", where), where);
    if (calibration.Find(camera.name) != nullptr)
      throw InputError(source, key, "key", "duplicate camera");
    calibration.cameras.push_back(std::move(camera));
  }
  calibration.ego_from_up_lidar = ParseSe3(internal::Require(root, "vehicle_SE3_up_lidar_", top),
                                           Where{source, "vehicle_SE3_up_lidar_"});
  calibration.ego_from_down_lidar =
      ParseSe3(internal::Require(root, "vehicle_SE3_down_lidar_", top),
               Where{source, "vehicle_SE3_down_lidar_"});
  return calibration;
}

VehicleCalibration ReadVehicleCalibration(const std::filesystem::path& path) {
  return ParseVehicleCalibration(ReadFileText(path), path);
}

}  // namespace bev::dataset::argoverse
