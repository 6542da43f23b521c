#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "geom/pose.h"

namespace bev::dataset::argoverse {

// poses/city_SE3_egovehicle_<ts>.json: {"rotation": [w,x,y,z], "translation": [x,y,z]},
// egovehicle -> city frame at that timestamp.
geom::Rigid3 ParseCityFromEgo(std::string_view json_text, const std::filesystem::path& source);
geom::Rigid3 ReadCityFromEgo(const std::filesystem::path& path);

// city_info.json: {"city_name": "PIT"}.
std::string ReadCityName(const std::filesystem::path& path);

// One record of per_sweep_annotations_amodal/tracked_object_labels_<ts>.json,
// in the egovehicle frame of that sweep. Box frame: x along length, y along
// width, z up; the centre is the geometric centre.
struct TrackedObject {
  Eigen::Vector3d center_ego = Eigen::Vector3d::Zero();
  // The file stores rotation as {x, y, z, w} (not nuScenes' [w, x, y, z]).
  Eigen::Quaterniond ego_from_object = Eigen::Quaterniond::Identity();
  double length_m = 0;
  double width_m = 0;
  double height_m = 0;
  std::string label_class;      // VEHICLE, PEDESTRIAN, ...
  std::string track_label_uuid;  // "" when absent
  std::int64_t timestamp_ns = 0;  // 0 when absent
  int occlusion = -1;             // -1 when absent
};
std::vector<TrackedObject> ParseTrackedObjects(std::string_view json_text,
                                               const std::filesystem::path& source);
std::vector<TrackedObject> ReadTrackedObjects(const std::filesystem::path& path);

// label-semantics.md: the Argoverse label_class -> index into
// dataset::kArgoverseClasses (dataset/class_tables.h), or -1 for classes the labels leave unmapped
// (ON_ROAD_OBSTACLE, OTHER_MOVER, STROLLER, ANIMAL, ...).
int ArgoverseClassIndex(std::string_view label_class);

}  // namespace bev::dataset::argoverse
