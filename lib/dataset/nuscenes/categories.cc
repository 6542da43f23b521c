#include "dataset/nuscenes/categories.h"

#include <array>
#include <utility>

#include "dataset/class_tables.h"

namespace bev::dataset::nuscenes {

int DetectionClassIndex(std::string_view category_name) {
  // nuscenes-devkit eval/detection: category_to_detection_name.
  static constexpr std::array<std::pair<std::string_view, std::string_view>, 14> kMapping = {{
      {"movable_object.barrier", "barrier"},
      {"vehicle.bicycle", "bicycle"},
      {"vehicle.bus.bendy", "bus"},
      {"vehicle.bus.rigid", "bus"},
      {"vehicle.car", "car"},
      {"vehicle.construction", "construction_vehicle"},
      {"vehicle.motorcycle", "motorcycle"},
      {"human.pedestrian.adult", "pedestrian"},
      {"human.pedestrian.child", "pedestrian"},
      {"human.pedestrian.construction_worker", "pedestrian"},
      {"human.pedestrian.police_officer", "pedestrian"},
      {"movable_object.trafficcone", "traffic_cone"},
      {"vehicle.trailer", "trailer"},
      {"vehicle.truck", "truck"},
  }};
  for (const auto& [category, detection_class] : kMapping)
    if (category == category_name) return kNuScenesClasses.IndexOf(detection_class);
  return -1;
}

}  // namespace bev::dataset::nuscenes
