#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "geom/polygon.h"
#include "geom/pose.h"

namespace bev::synth {

// A procedural city in a dataset's global frame ("world": x east, y north, z up,
// metres; the ground is the plane z = 0). Everything here is ground truth that a
// test may use to compute expected labels without the label code.

// Layout of one location. The road grid spans
// [origin_m, origin_m + (blocks_x, blocks_y) * block_pitch_m].
struct WorldOptions {
  std::string location = "boston-seaport";
  Eigen::Vector2d origin_m{300.0, 600.0};
  int blocks_x = 6;
  int blocks_y = 6;
  double block_pitch_m = 110.0;   // distance between parallel road centrelines
  double road_width_m = 14.0;     // kerb to kerb: 2 driving + 2 parking lanes
  double walkway_width_m = 3.0;
  double kerb_radius_m = 4.0;     // fillet of the drivable area's concave corners
  bool drive_on_left = false;     // Singapore drives on the left
};

// Options of the two nuScenes locations we synthesise ("boston-seaport",
// "singapore-onenorth") and of the two Argoverse cities ("MIA", "PIT"). Each has
// its own origin so that coordinates look like the real maps'. Unknown names get
// boston-seaport's layout under that name.
WorldOptions LocationOptions(std::string_view location);

enum class MapLayer { kDrivableArea, kPedCrossing, kWalkway, kCarpark };
std::string_view MapLayerName(MapLayer layer);  // drivable_area, ped_crossing, walkway, carpark_area

// A polygon of one map layer in world metres. `valid` is known by construction:
// GEOS-built features are valid (checked with GEOSisValid when built); the
// deliberately self-intersecting "bow-ties" are not.
struct MapFeature {
  MapLayer layer = MapLayer::kDrivableArea;
  geom::Polygon2 polygon;
  bool valid = true;
};

// A road centreline (polyline, world metres) with its kerb-to-kerb width.
struct Road {
  std::vector<geom::Point2> centerline_m;
  double width_m = 0.0;
};

// A building: a footprint ring (counter-clockwise, simple) extruded from z = 0
// to z = height_m. LiDAR rays hit its walls and roof.
struct Building {
  geom::Ring footprint;
  double height_m = 0.0;
};

// The lane-level layers of the map expansion, built from the same road strips
// as the drivable area: road segments tile the drivable area (intersections
// and the stretches between them), each stretch splits along its centreline
// into one road block per direction, and each block holds one driving lane
// (lane_width_m from the centreline; the rest to the kerb is the parking lane).
// Dividers lie inside the drivable area: the road divider on the centreline,
// a lane divider at each driving lane's kerb-side edge, both stopping short of
// the crossings. Stop lines cross each inbound driving lane just before its
// crossing. Indices refer to the vectors of RoadMap, and `crossing` to the
// valid ped_crossing features in World::features order.
enum class StopLineType { kPedCrossing, kTrafficLight, kStopSign };
std::string_view StopLineTypeName(StopLineType type);  // PED_CROSSING, TRAFFIC_LIGHT, STOP_SIGN

struct RoadSegment {
  geom::Polygon2 polygon;
  bool is_intersection = false;
  int drivable_feature = -1;  // the World::features drivable polygon it lies in
};
struct RoadBlock {
  geom::Polygon2 polygon;
  int segment = -1;
};
struct Lane {
  geom::Polygon2 polygon;
  int segment = -1;
  int block = -1;
};
struct StopLine {
  geom::Polygon2 polygon;
  StopLineType type = StopLineType::kPedCrossing;
  int crossing = -1;  // the crossing it guards (kPedCrossing only)
  int block = -1;
};
struct Divider {
  std::vector<geom::Point2> points;  // an open polyline
  int segment = -1;
};
struct RoadMap {
  double lane_width_m = 5.0;
  std::vector<RoadSegment> segments;
  std::vector<RoadBlock> blocks;
  std::vector<Lane> lanes;
  std::vector<StopLine> stop_lines;
  std::vector<int> crossing_segment;  // per valid crossing: its road segment
  std::vector<Divider> road_dividers;
  std::vector<Divider> lane_dividers;
};

struct World {
  WorldOptions options;
  RoadMap road_map;
  std::vector<Road> roads;
  // Layers in the order drivable, ped_crossing, walkway, carpark; invalid ones
  // are mixed in where they were built.
  std::vector<MapFeature> features;
  std::vector<Building> buildings;
  // The routable road grid: junction positions and, per junction, the sorted
  // indices of the junctions joined to it by a road. The curved road is not in it.
  std::vector<geom::Point2> junctions;
  std::vector<std::vector<int>> neighbors;
  // Where PlaceObjects may put things, unioned once here (disjoint, valid
  // polygons): the valid drivable area, walkways and car parks, and what
  // vehicles keep off (intersections, crossings grown by 1 m).
  struct PlacementAreas {
    std::vector<geom::Polygon2> drivable, walkway, carpark, keep_out;
  } placement;
  // Bounding box of all features, world metres.
  Eigen::Vector2d min_m = Eigen::Vector2d::Zero();
  Eigen::Vector2d max_m = Eigen::Vector2d::Zero();
};

// Deterministic: the same options and seed give the same world, bit for bit.
World BuildWorld(const WorldOptions& options, std::uint64_t seed);

// ---------------------------------------------------------------------------
// Ego trajectory: a route over the junction graph, driven in the right-hand
// (or left-hand) lane at constant speed, corners rounded by circular arcs.

struct Pose2 {
  double x_m = 0.0;
  double y_m = 0.0;
  double yaw_rad = 0.0;  // heading of the ego x axis, counter-clockwise from world +x
};

// world_from_ego with z = 0, no roll or pitch.
geom::Rigid3 ToRigid3(const Pose2& pose);

// A piece of constant curvature (0 = straight) starting at `start` with heading
// `start_heading_rad`; positive curvature turns left.
struct PathSegment {
  geom::Point2 start = geom::Point2::Zero();
  double start_heading_rad = 0.0;
  double length_m = 0.0;
  double curvature_per_m = 0.0;
};

struct EgoPath {
  std::vector<PathSegment> segments;
  std::vector<double> segment_start_m;  // arc length where each segment begins
  double length_m = 0.0;
  double speed_mps = 0.0;
  std::vector<int> route;  // junction indices visited
};

struct EgoPathOptions {
  double min_length_m = 300.0;   // route grows until at least this long
  double speed_mps = 8.0;
  double lane_offset_m = 3.5;    // lane centre from the road centreline
  double turn_radius_m = 6.0;
};

// A route that never drives the same road twice, starting at a junction chosen
// by `seed`. BEV_CHECKs that the grid allows `min_length_m`.
EgoPath PlanEgoPath(const World& world, const EgoPathOptions& options, std::uint64_t seed);

// Pose at arc length s (clamped to [0, length]).
Pose2 PoseAtDistance(const EgoPath& path, double s_m);
// Pose at time_s seconds after the path start (s = speed * t).
inline Pose2 EgoPoseAt(const EgoPath& path, double time_s) {
  return PoseAtDistance(path, path.speed_mps * time_s);
}

// ---------------------------------------------------------------------------
// Objects. A dataset-neutral kind that maps to every nuScenes category and
// every Argoverse 1.1 class.

enum class ObjectKind {
  kCar, kTruck, kBusRigid, kBusBendy, kTrailer, kConstructionVehicle,
  kPedestrianAdult, kPedestrianChild, kConstructionWorker, kPoliceOfficer,
  kMotorcycle, kBicycle, kTrafficCone, kBarrier,
  // Unmapped in the nuScenes detection classes:
  kAnimal, kDebris, kPushablePullable, kBicycleRack, kPoliceCar, kAmbulance,
  kStroller, kWheelchair, kPersonalMobility,
  // Argoverse-only distinctions (riders, mopeds, generic movers/obstacles):
  kBicyclist, kMotorcyclist, kMoped, kOtherMover, kOnRoadObstacle,
};
inline constexpr int kNumObjectKinds = 28;

std::span<const ObjectKind> AllObjectKinds();
std::string_view NuScenesCategory(ObjectKind kind);  // e.g. "vehicle.car"
std::string_view ArgoverseClass(ObjectKind kind);    // e.g. "VEHICLE"
// Typical size (length along box x, width along y, height), metres.
Eigen::Vector3d NominalSizeLwh(ObjectKind kind);

// An oriented 3-D box standing on the ground: centre z = height / 2. Box frame:
// x along length, y along width, z up; yaw about world z.
struct Box3 {
  Eigen::Vector3d center_world = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
  double length_m = 0.0;
  double width_m = 0.0;
  double height_m = 0.0;
};

// True when `point_world` is inside the closed box (faces included).
bool BoxContains(const Box3& box, const Eigen::Vector3d& point_world);

// An object that stands at `start_xy` until `move_start_s`, moves with
// `velocity_mps` until `move_end_s`, then stands (velocity zero = static).
// Times are seconds from the start of its scene.
struct Object {
  ObjectKind kind = ObjectKind::kCar;
  double length_m = 0.0;
  double width_m = 0.0;
  double height_m = 0.0;
  geom::Point2 start_xy = geom::Point2::Zero();
  double yaw_rad = 0.0;
  geom::Point2 velocity_mps = geom::Point2::Zero();
  double move_start_s = 0.0;
  double move_end_s = 0.0;

  bool moving() const { return velocity_mps.squaredNorm() > 0.0 && move_end_s > move_start_s; }
  Box3 BoxAt(double time_s) const;
};

struct ObjectOptions {
  double duration_s = 20.0;    // scene length the motion windows must cover
  double beyond_end_m = 60.0;  // keep placing near the path this far past its last pose
  double reach_m = 70.0;       // objects stand within this distance of the path
  // How full each kind of place is (chance per slot).
  double parking_occupancy = 0.75;   // kerb-side parking lanes
  double traffic_occupancy = 0.5;   // driving lanes
  double walker_occupancy = 0.2;   // walkway inner lines (walking)
  double stander_occupancy = 0.15;   // walkway outer lines (standing, bicycles, racks, trolleys)
  double crossing_chance = 0.35;    // a crossing with people on it
  double carpark_occupancy = 0.2;  // car park stalls
  double work_zone_chance = 0.09;   // per street side: barriers and cones around a closed kerb lane
  double kerb_cone_chance = 0.06;   // an empty kerb space holding cones
};

// Objects placed like a city within reach_m of `path`, on every street of the
// grid: vehicles parked bumper to bumper along the kerbs and in the car parks'
// stall rows, traffic in the driving lanes heading along the lane (one speed
// per lane, some lanes standing at a red light), pedestrians walking along the
// walkways and across the crossings, people and things standing on the
// walkways, and work zones (a kerb lane closed by a line of barriers, cones at
// its ends and along it, workers inside, a construction vehicle after it).
// Kinds are drawn per place from mixes tuned to nuScenes' category shares
// (unmapped categories ~5 %). Nothing stands on intersections, crossings
// (except the people crossing) or stop lines; no two objects' footprints
// overlap at any time (movers are checked over their whole run, and movers of
// one lane move in lockstep), nor the ego's swept footprint over the scene;
// movers stop before the end of their lane or walkway. One stopped truck
// stands in the ego lane just beyond the scene's end. The first placements
// take every ObjectKind where it fits, so each kind occurs in every scene long
// enough to hold them.
std::vector<Object> PlaceObjects(const World& world, const EgoPath& path,
                                 const ObjectOptions& options, std::uint64_t seed);

// Boxes of `objects` at `time_s`, in order.
std::vector<Box3> BoxesAt(std::span<const Object> objects, double time_s);

}  // namespace bev::synth
