#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/layer_set.h"
#include "geom/polygon.h"
#include "geom/pose.h"

namespace bev::scene {

// Dataset-neutral input of the label code. Both readers (nuScenes, Argoverse)
// produce these, so labels/ cannot tell which dataset it has. "world" is the
// dataset's global frame: nuScenes' global (map) frame, Argoverse's city frame.

// One camera image of a sample. Camera frame: x right, y down, z forward.
struct Camera {
  std::string channel;     // CAM_FRONT, ring_front_center, ...
  std::string key;         // unique output key: nuScenes sample_data token,
                           // Argoverse "<log>_<camera>_<timestamp>"
  std::string image_path;  // relative to the dataset root
  std::int64_t timestamp = 0;  // dataset units: µs (nuScenes), ns (Argoverse)
  int width_px = 0;
  int height_px = 0;
  Eigen::Matrix3d intrinsics = Eigen::Matrix3d::Identity();
  geom::Rigid3 ego_from_camera = geom::Rigid3::Identity();
  // nuScenes: global_from_ego at the camera's own timestamp * ego_from_camera.
  // Argoverse: city_from_ego at the LiDAR timestamp * ego_from_camera.
  geom::Rigid3 world_from_camera = geom::Rigid3::Identity();
};

// A 3-D box. Box frame: x along length, y along width, z up; centre is the
// geometric centre.
struct Box {
  Eigen::Vector3d center_world = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_box_rotation = Eigen::Matrix3d::Identity();
  double length_m = 0;
  double width_m = 0;
  double height_m = 0;
  std::string category;     // the dataset's own name (vehicle.car, VEHICLE, ...): what
                            // a layer set's box sources match
  int class_index = -1;     // the dataset's detection class (its reader's table), for
                            // statistics; labels go by category; -1 = none
  int num_lidar_points = -1;  // -1 = unknown
  int visibility_bin = 0;     // nuScenes 1..4, 0 = unknown
};

// One LiDAR sweep. Points are in the sensor (or ego, for Argoverse) frame that
// `world_from_points` maps to the world; `origin_in_points` is the sensor's
// optical centre in that frame (zero for nuScenes, the lidar mount for Argoverse).
struct Sweep {
  std::vector<Eigen::Vector3f> points;
  geom::Rigid3 world_from_points = geom::Rigid3::Identity();
  Eigen::Vector3d origin_in_points = Eigen::Vector3d::Zero();
  std::int64_t timestamp = 0;
};

// A map polygon of one map layer, in world x, y.
struct MapPolygon {
  std::string layer;  // the map's layer name: drivable_area, ped_crossing, carpark_area, ...
  geom::Polygon2 world;
  bool valid = true;  // false: self-intersecting or otherwise invalid (GEOS isValid)
  std::string token;  // the map record's token (its layer's record, not the polygon's); may be empty
  std::vector<RecordField> fields;  // the record's fields a layer set filters on
};

// A map line (lane or road divider) of one map layer, in world x, y: an open
// polyline of at least one vertex.
struct MapLine {
  std::string layer;  // road_divider, lane_divider, ...
  std::vector<geom::Point2> world;
  std::string token;  // the map record's token (road_divider / lane_divider record); may be empty
  std::vector<RecordField> fields;  // the record's fields a layer set filters on
};

// A class raster in world coordinates (Argoverse drivable area): pixel (col, row)
// = pixel_from_world * (x, y, 1). Values are 0/1 (or 0..255), row-major.
struct RasterMap {
  std::string layer;  // drivable_area
  int rows = 0;
  int cols = 0;
  std::vector<std::uint8_t> values;
  Eigen::Matrix3d pixel_from_world = Eigen::Matrix3d::Identity();
};

// Everything needed to label the cameras of one LiDAR time.
struct Sample {
  std::string dataset;      // "nuscenes" | "argoverse"
  std::string group;        // scene name / log id
  std::string token;        // sample token / "<log>_<lidar timestamp>"
  std::string location;     // map location / city
  std::int64_t timestamp = 0;  // the LiDAR keyframe's, dataset units (µs / ns)
  // The ego pose at the LiDAR keyframe time and the LiDAR's mount, the same
  // convention for both datasets (nuScenes: LIDAR_TOP's ego_pose and
  // calibrated_sensor; Argoverse: the sweep's city pose and the up LiDAR).
  geom::Rigid3 world_from_ego = geom::Rigid3::Identity();
  geom::Rigid3 ego_from_lidar = geom::Rigid3::Identity();
  // Their rotations as the dataset records them, [w, x, y, z], not
  // renormalised: BEVFusion's protocol builds its float32 matrices from these
  // (pyquaternion's arithmetic), and their last bits decide rounding ties.
  std::array<double, 4> world_from_ego_wxyz{1, 0, 0, 0};
  std::array<double, 4> ego_from_lidar_wxyz{1, 0, 0, 0};
  std::vector<Camera> cameras;
  std::vector<Box> boxes;
  Sweep sweep;
  std::vector<Sweep> previous_sweeps;  // optional accumulation, newest first
  // The city raster (Argoverse); shared across the samples of a city. Map
  // polygons are not here: a location's are indexed once (labels::MapIndex).
  std::shared_ptr<const RasterMap> raster_map;
};

}  // namespace bev::scene
