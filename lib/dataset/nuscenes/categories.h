#pragma once

#include <string_view>

namespace bev::dataset::nuscenes {

// The nuScenes detection benchmark's mapping of a category name to its ten
// classes, as an index into dataset::kNuScenesClasses (dataset/class_tables.h): car 4, truck 5, bus 6,
// trailer 7, construction_vehicle 8, pedestrian 9, motorcycle 10, bicycle 11,
// traffic_cone 12, barrier 13. Every other category (animal, debris,
// stroller, emergency vehicles, ...) gives -1 (unmapped).
int DetectionClassIndex(std::string_view category_name);

}  // namespace bev::dataset::nuscenes
