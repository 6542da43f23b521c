#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "geom/pose.h"
#include "synth/world.h"

namespace bev::synth {

// An ideal spinning LiDAR: every beam fires at every azimuth step, rays are cast
// exactly against the ground plane z = 0, the boxes and the buildings' walls and
// roofs, and the nearest hit within [min_range_m, max_range_m] is returned.
// Sensor frame: x forward, y left, z up (nuScenes LIDAR_TOP is mounted rotated;
// the caller's world_from_sensor carries that).

struct Beam {
  double elevation_rad = 0.0;  // above the sensor's x-y plane
  int ring = 0;                // the ring index written to the point
  int lidar = 0;               // which physical lidar fires it (Argoverse: 0 up, 1 down)
};

struct BeamModel {
  std::vector<Beam> beams;
  int azimuth_steps = 1024;  // per revolution, evenly spaced from azimuth 0
  double min_range_m = 1.0;
  double max_range_m = 100.0;
};

// 32 beams, elevation -30.67 .. +10.67 deg (Velodyne HDL-32E, as nuScenes),
// azimuth steps chosen so that beams * steps ~= target_rays.
BeamModel NuScenesBeamModel(int target_rays = 34816);
// 64 beams from two stacked 32-beam lidars, -25 .. +15 deg; rings 0..31 of the
// lower lidar interleave with rings 0..31 of the upper one (Argoverse laser_number).
BeamModel ArgoverseBeamModel(int target_rays = 65536);

enum class Surface : std::uint8_t { kGround = 0, kBox = 1, kBuilding = 2 };

struct RayHit {
  double range_m = 0.0;
  Surface surface = Surface::kGround;
  int index = -1;  // box or building index; -1 for the ground
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_world = Eigen::Vector3d::Zero();  // of the surface hit, facing the ray
};

// Nearest hit of the ray origin + t * direction (direction need not be unit;
// range_m is in metres), t in (min_range_m, max_range_m]. Brute force over all
// boxes and buildings: for tests and occasional queries.
std::optional<RayHit> CastRay(const World& world, std::span<const Box3> boxes,
                              const Eigen::Vector3d& origin_world,
                              const Eigen::Vector3d& direction_world, double min_range_m,
                              double max_range_m);

struct LidarPoint {
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d point_sensor = Eigen::Vector3d::Zero();
  Surface surface = Surface::kGround;
  int surface_index = -1;
  int ring = 0;
  int lidar = 0;
  float intensity = 0.0f;
};

// One instantaneous sweep from `world_from_sensor`, points ordered by azimuth
// step then beam. Box returns are moved 2 mm into the box along the hit face's
// normal so that points stored as float32 still count as inside the box
// (num_lidar_pts); ground returns have world z exactly 0. Cost: one pass over
// the boxes and buildings within range, then ~ a few candidates per ray.
std::vector<LidarPoint> CastSweep(const World& world, std::span<const Box3> boxes,
                                  const geom::Rigid3& world_from_sensor, const BeamModel& model);

// Fraction of a 3x3x3 lattice of points inside box `box_index` (at 1/6, 1/2,
// 5/6 of each side) whose straight line from `origin_world` reaches it without
// crossing another box or a building. A stand-in for annotated visibility.
double VisibleFraction(const World& world, std::span<const Box3> boxes, int box_index,
                       const Eigen::Vector3d& origin_world);

// nuScenes visibility token "1".."4" for a visible fraction (0-40, 40-60, 60-80, 80-100 %).
int VisibilityBin(double visible_fraction);

}  // namespace bev::synth
