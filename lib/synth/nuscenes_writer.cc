#include "synth/nuscenes_writer.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>
#include <stdexcept>

#include "core/check.h"
#include "core/files.h"
#include "imageio/jpeg.h"
#include "imageio/png.h"
#include "synth/json_out.h"
#include "synth/lidar_sim.h"
#include "synth/random.h"

namespace bev::synth {
namespace {

using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;
constexpr std::int64_t kKeyframeInterval_us = 500000;  // 2 Hz
constexpr std::int64_t kSceneGap_us = 30000000;         // scenes of a log start 30 s apart

// ---- Sensor rig. -------------------------------------------------------------

struct RigSensor {
  const char* channel;
  const char* modality;
  double yaw_deg;  // optical axis (cameras) / x axis (radars) in the ego frame
  Vector3d translation;
  double focal_px, cx_px, cy_px;  // cameras
  std::int64_t offset_us;         // capture time relative to the LIDAR_TOP keyframe
  int hz;
};

// Mounting like the real nuScenes car (LIDAR_TOP on the roof, six cameras at
// 0, +-55, +-110 and 180 deg); cameras fire as the lidar sweeps past them.
const std::vector<RigSensor>& Rig() {
  static const std::vector<RigSensor> rig = {
      {"LIDAR_TOP", "lidar", -90.0, {0.944, 0.0, 1.840}, 0, 0, 0, 0, 20},
      {"CAM_FRONT", "camera", 0.0, {1.70, 0.016, 1.51}, 1266.0, 816.0, 491.0, -35500, 12},
      {"CAM_FRONT_LEFT", "camera", 55.0, {1.52, 0.495, 1.51}, 1272.0, 826.0, 480.0, -43100, 12},
      {"CAM_FRONT_RIGHT", "camera", -55.0, {1.55, -0.493, 1.50}, 1261.0, 808.0, 495.0, -27600, 12},
      {"CAM_BACK_LEFT", "camera", 110.0, {1.04, 0.485, 1.59}, 1257.0, 792.0, 493.0, -500, 12},
      {"CAM_BACK_RIGHT", "camera", -110.0, {1.01, -0.481, 1.56}, 1259.0, 807.0, 501.0, -20100, 12},
      {"CAM_BACK", "camera", 180.0, {0.028, 0.003, 1.58}, 809.0, 829.0, 482.0, -10400, 12},
      {"RADAR_FRONT", "radar", 0.0, {3.41, 0.0, 0.50}, 0, 0, 0, -31000, 12},
      {"RADAR_FRONT_LEFT", "radar", 90.0, {2.42, 0.80, 0.78}, 0, 0, 0, -39000, 12},
      {"RADAR_FRONT_RIGHT", "radar", -90.0, {2.42, -0.80, 0.78}, 0, 0, 0, -24000, 12},
      {"RADAR_BACK_LEFT", "radar", 180.0, {-0.56, 0.62, 0.53}, 0, 0, 0, -6000, 12},
      {"RADAR_BACK_RIGHT", "radar", 180.0, {-0.56, -0.62, 0.53}, 0, 0, 0, -15000, 12},
  };
  return rig;
}
constexpr int kNumCameras = 6;
constexpr int kFirstRadar = 7;

// Categories with the lidarseg class index nuScenes stores as `index`.
struct CategoryRow {
  const char* name;
  int index;
  const char* description;
};
constexpr CategoryRow kCategories[] = {
    {"animal", 1, "All animals, e.g. cats, rats, dogs, deer, birds."},
    {"human.pedestrian.adult", 2, "Adult subcategory."},
    {"human.pedestrian.child", 3, "Child subcategory."},
    {"human.pedestrian.construction_worker", 4, "Construction worker."},
    {"human.pedestrian.personal_mobility", 5, "A small electric or self-propelled vehicle."},
    {"human.pedestrian.police_officer", 6, "Police officer."},
    {"human.pedestrian.stroller", 7, "Strollers."},
    {"human.pedestrian.wheelchair", 8, "Wheelchairs."},
    {"movable_object.barrier", 9, "Temporary road barrier."},
    {"movable_object.debris", 10, "Movable object that is left on the driveable surface."},
    {"movable_object.pushable_pullable", 11, "Objects that a pedestrian may push or pull."},
    {"movable_object.trafficcone", 12, "All types of traffic cone."},
    {"static_object.bicycle_rack", 13, "Area or device intended to park or secure bicycles."},
    {"vehicle.bicycle", 14, "Human or electric powered 2-wheeled vehicle."},
    {"vehicle.bus.bendy", 15, "Bendy bus subcategory."},
    {"vehicle.bus.rigid", 16, "Rigid bus subcategory."},
    {"vehicle.car", 17, "Vehicle designed primarily for personal use."},
    {"vehicle.construction", 18, "Vehicles primarily designed for construction."},
    {"vehicle.emergency.ambulance", 19, "All types of ambulances."},
    {"vehicle.emergency.police", 20, "All types of police vehicles."},
    {"vehicle.motorcycle", 21, "Gasoline or electric powered 2-wheeled vehicle."},
    {"vehicle.trailer", 22, "Any vehicle trailer."},
    {"vehicle.truck", 23, "Vehicles primarily designed to haul cargo."},
};

constexpr std::pair<const char*, const char*> kAttributes[] = {
    {"vehicle.moving", "Vehicle is moving."},
    {"vehicle.stopped", "Vehicle, with a driver inside, is stationary."},
    {"vehicle.parked", "Vehicle is stationary with no immediate intent to move."},
    {"cycle.with_rider", "There is a rider on the cycle."},
    {"cycle.without_rider", "There is no rider on the cycle."},
    {"pedestrian.sitting_lying_down", "The pedestrian is sitting or lying down."},
    {"pedestrian.standing", "The pedestrian is standing."},
    {"pedestrian.moving", "The pedestrian is moving."},
};

std::vector<std::string> AttributesFor(ObjectKind kind, bool moving) {
  switch (kind) {
    case ObjectKind::kCar: case ObjectKind::kTruck: case ObjectKind::kBusRigid:
    case ObjectKind::kBusBendy: case ObjectKind::kTrailer: case ObjectKind::kConstructionVehicle:
    case ObjectKind::kPoliceCar: case ObjectKind::kAmbulance:
      return {moving ? "vehicle.moving" : "vehicle.parked"};
    case ObjectKind::kBicycle: case ObjectKind::kMotorcycle: case ObjectKind::kMoped:
      return {"cycle.without_rider"};
    case ObjectKind::kBicyclist: case ObjectKind::kMotorcyclist:
      return {"cycle.with_rider"};
    case ObjectKind::kPedestrianAdult: case ObjectKind::kPedestrianChild:
    case ObjectKind::kConstructionWorker: case ObjectKind::kPoliceOfficer:
      return {moving ? "pedestrian.moving" : "pedestrian.standing"};
    default:
      return {};
  }
}

const char* kDescriptionParts[] = {"Parked cars", "peds on sidewalk", "wait at intersection",
                                   "turn left", "turn right", "ped crossing", "bus stop",
                                   "construction zone", "following a truck", "car park entrance"};

bool IsRadar(int sensor) { return sensor >= kFirstRadar; }

Eigen::Matrix3d Rz(double a) { return Eigen::AngleAxisd(a, Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d Ry(double a) { return Eigen::AngleAxisd(a, Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d Rx(double a) { return Eigen::AngleAxisd(a, Vector3d::UnitX()).toRotationMatrix(); }

std::array<double, 4> YawQuaternion(double yaw_rad) {
  return geom::QuaternionWxyz(Rz(yaw_rad));
}

// Scene time (seconds on the path) of a timestamp.
double PathTime(const SynthScene& scene, std::int64_t timestamp_us) {
  return static_cast<double>(timestamp_us - scene.start_us) * 1e-6;
}

std::string CivilDate(std::int64_t timestamp_us, int utc_offset_h, bool with_time) {
  using namespace std::chrono;
  const sys_time<microseconds> t{microseconds(timestamp_us + utc_offset_h * 3600LL * 1000000LL)};
  const sys_days day = floor<days>(t);
  const year_month_day ymd{day};
  const hh_mm_ss<seconds> hms{floor<seconds>(t - day)};
  char buf[64];
  if (with_time)
    std::snprintf(buf, sizeof buf, "%04d-%02u-%02u-%02ld-%02ld-%02lld", static_cast<int>(ymd.year()),
                  static_cast<unsigned>(ymd.month()), static_cast<unsigned>(ymd.day()),
                  static_cast<long>(hms.hours().count()), static_cast<long>(hms.minutes().count()),
                  static_cast<long long>(hms.seconds().count()));
  else
    std::snprintf(buf, sizeof buf, "%04d-%02u-%02u", static_cast<int>(ymd.year()),
                  static_cast<unsigned>(ymd.month()), static_cast<unsigned>(ymd.day()));
  return buf;
}

// ---- A class raster of a location, for cheap camera images. -------------------

struct MapRaster {
  Eigen::Vector2d min_m;
  double resolution_m = 0.5;
  int cols = 0, rows = 0;
  std::vector<std::uint8_t> cls;  // 0 none, 1 drivable, 2 crossing, 3 walkway, 4 carpark
  std::uint8_t At(double x, double y) const {
    const double c = (x - min_m.x()) / resolution_m, r = (y - min_m.y()) / resolution_m;
    if (!(c >= 0 && r >= 0 && c < cols && r < rows)) return 0;
    return cls[static_cast<std::size_t>(r) * cols + static_cast<std::size_t>(c)];
  }
};

// Even-odd scanline fill of each valid feature at cell centres; later layers
// with higher priority overwrite (crossings over drivable area).
MapRaster RasterizeWorld(const World& world) {
  MapRaster raster;
  raster.min_m = world.min_m - Eigen::Vector2d(20, 20);
  const Eigen::Vector2d size = world.max_m - world.min_m + Eigen::Vector2d(40, 40);
  raster.cols = static_cast<int>(std::ceil(size.x() / raster.resolution_m));
  raster.rows = static_cast<int>(std::ceil(size.y() / raster.resolution_m));
  raster.cls.assign(static_cast<std::size_t>(raster.cols) * raster.rows, 0);
  auto value_of = [](MapLayer layer) -> std::uint8_t {
    switch (layer) {
      case MapLayer::kDrivableArea: return 1;
      case MapLayer::kPedCrossing: return 2;
      case MapLayer::kWalkway: return 3;
      case MapLayer::kCarpark: return 4;
    }
    return 0;
  };
  for (const MapLayer layer : {MapLayer::kCarpark, MapLayer::kWalkway, MapLayer::kDrivableArea,
                               MapLayer::kPedCrossing}) {
    for (const MapFeature& f : world.features) {
      if (f.layer != layer || !f.valid) continue;
      double y_lo = 1e300, y_hi = -1e300;
      for (const auto& p : f.polygon.exterior) y_lo = std::min(y_lo, p.y()), y_hi = std::max(y_hi, p.y());
      const int r0 = std::max(0, static_cast<int>((y_lo - raster.min_m.y()) / raster.resolution_m));
      const int r1 = std::min(raster.rows - 1, static_cast<int>((y_hi - raster.min_m.y()) / raster.resolution_m));
      std::vector<double> xs;
      for (int r = r0; r <= r1; ++r) {
        const double y = raster.min_m.y() + (r + 0.5) * raster.resolution_m;
        xs.clear();
        auto scan = [&](const geom::Ring& ring) {
          for (std::size_t i = 0; i < ring.size(); ++i) {
            const auto& a = ring[i];
            const auto& b = ring[(i + 1) % ring.size()];
            if ((a.y() <= y) == (b.y() <= y)) continue;
            xs.push_back(a.x() + (y - a.y()) * (b.x() - a.x()) / (b.y() - a.y()));
          }
        };
        scan(f.polygon.exterior);
        for (const auto& hole : f.polygon.holes) scan(hole);
        std::sort(xs.begin(), xs.end());
        for (std::size_t i = 0; i + 1 < xs.size(); i += 2) {
          const int c0 = std::max(0, static_cast<int>(std::ceil((xs[i] - raster.min_m.x()) / raster.resolution_m - 0.5)));
          const int c1 = std::min(raster.cols, static_cast<int>(std::ceil((xs[i + 1] - raster.min_m.x()) / raster.resolution_m - 0.5)));
          for (int c = c0; c < c1; ++c) raster.cls[static_cast<std::size_t>(r) * raster.cols + c] = value_of(layer);
        }
      }
    }
  }
  return raster;
}

// Sky above the horizon, the map's ground classes below it, hazed with distance.
std::vector<std::uint8_t> RenderCamera(const MapRaster& raster, const geom::Rigid3& world_from_camera,
                                       const Eigen::Matrix3d& intrinsics, int width, int height) {
  static constexpr std::uint8_t kColours[5][3] = {
      {92, 118, 72}, {78, 78, 84}, {215, 215, 210}, {165, 158, 148}, {112, 104, 126}};
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(width) * height * 3);
  const Eigen::Matrix3d a = world_from_camera.linear() * intrinsics.inverse();
  const Vector3d o = world_from_camera.translation();
  for (int v = 0; v < height; ++v) {
    std::uint8_t* row = rgb.data() + static_cast<std::size_t>(v) * width * 3;
    const Vector3d base = a.col(1) * (v + 0.5) + a.col(2);
    for (int u = 0; u < width; ++u) {
      const Vector3d d = a.col(0) * (u + 0.5) + base;
      const double horizontal = std::sqrt(d.x() * d.x() + d.y() * d.y());  // hypot() is 10x slower
      double r, g, b;
      if (d.z() < -1e-9) {
        const double t = -o.z() / d.z();
        const double dist = t * horizontal;
        const std::uint8_t c = raster.At(o.x() + t * d.x(), o.y() + t * d.y());
        const double haze = std::min(1.0, dist / 250.0);
        r = kColours[c][0] * (1 - haze) + 180 * haze;
        g = kColours[c][1] * (1 - haze) + 190 * haze;
        b = kColours[c][2] * (1 - haze) + 200 * haze;
      } else {
        const double up = std::min(1.0, d.z() / horizontal * 3.0);
        r = 185 - 60 * up, g = 205 - 40 * up, b = 230 - 10 * up;
      }
      row[3 * u] = static_cast<std::uint8_t>(r);
      row[3 * u + 1] = static_cast<std::uint8_t>(g);
      row[3 * u + 2] = static_cast<std::uint8_t>(b);
    }
  }
  return rgb;
}

// Blob writes: plain writes, no fsync; a fixture interrupted midway is regenerated.
std::int64_t WriteBlob(const std::filesystem::path& path, const void* data, std::size_t size) {
  std::filesystem::create_directories(path.parent_path());
  // Through a fresh temp file and a rename: never writes through a symlink
  // planted at `path`.
  WriteFileAtomic(path, std::span<const std::uint8_t>(static_cast<const std::uint8_t*>(data), size),
                  Durability::kProcessCrashSafe);
  return static_cast<std::int64_t>(size);
}

}  // namespace

int NumScenes(const NuScenesSynthOptions& options) {
  switch (options.scale) {
    case NuScenesScale::kMini: return 10;
    case NuScenesScale::kTrainval: return 850;
    case NuScenesScale::kCustom: return options.num_scenes;
  }
  return 0;
}

int NumSamples(const NuScenesSynthOptions& options, int scene_index) {
  // Real scenes hold 39-41 samples; the first few get 41 so totals match
  // v1.0-mini (404) and v1.0-trainval (34,149).
  switch (options.scale) {
    case NuScenesScale::kMini: return scene_index < 4 ? 41 : 40;
    case NuScenesScale::kTrainval: return scene_index < 149 ? 41 : 40;
    case NuScenesScale::kCustom: return options.samples_per_scene;
  }
  return 0;
}

NuScenesScenario BuildNuScenesScenario(const NuScenesSynthOptions& options) {
  BEV_CHECK(NumScenes(options) >= 1);
  NuScenesScenario scenario;
  scenario.options = options;
  scenario.locations = {"boston-seaport", "singapore-onenorth"};
  for (const std::string& location : scenario.locations) {
    scenario.worlds.push_back(BuildWorld(LocationOptions(location), options.seed));
    scenario.map_tokens.push_back(Token(options.seed, "map:" + location));
  }
  const int scenes = NumScenes(options);
  // ~12.5 scenes per log as in v1.0-trainval (68 logs), both locations when >= 2 scenes.
  const int num_logs = std::max(std::min(scenes, 2), (scenes * 2 + 24) / 25);
  for (int j = 0; j < num_logs; ++j) {
    Rng rng(SubSeed(options.seed, "log", j));
    SynthLog log;
    log.location = scenario.locations[j % 2];
    const bool boston = j % 2 == 0;
    const int utc_offset_h = boston ? -4 : 8;
    log.vehicle = boston ? "n008" : "n015";
    const std::int64_t start_us = 1531281439800000LL + j * 3LL * 86400LL * 1000000LL +
                                  static_cast<std::int64_t>(rng.Below(3600)) * 1000000LL;
    log.start_us = start_us;
    log.token = Token(options.seed, "log:" + std::to_string(j));
    log.date_captured = CivilDate(start_us, utc_offset_h, false);
    log.logfile = log.vehicle + "-" + CivilDate(start_us, utc_offset_h, true) +
                  (boston ? "-0400" : "+0800");
    const int num_sensors = options.metadata_only ? static_cast<int>(Rig().size()) : kFirstRadar;
    for (int s = 0; s < num_sensors; ++s) {
      const RigSensor& rig = Rig()[s];
      SensorCalibration cal;
      cal.channel = rig.channel;
      cal.modality = rig.modality;
      cal.sensor_token = Token(options.seed, std::string("sensor:") + rig.channel);
      cal.token = Token(options.seed, "calibrated_sensor:" + std::to_string(j) + ":" + rig.channel);
      // Each log's calibration differs slightly, as the real ones do.
      cal.translation = rig.translation + Vector3d(rng.Uniform(-0.01, 0.01), rng.Uniform(-0.01, 0.01),
                                                   rng.Uniform(-0.01, 0.01));
      const double yaw = (rig.yaw_deg + rng.Uniform(-0.3, 0.3)) * kDeg;
      const double pitch = rng.Uniform(-0.3, 0.3) * kDeg, roll = rng.Uniform(-0.2, 0.2) * kDeg;
      Eigen::Matrix3d rotation;
      if (cal.modality == "camera") {
        // Columns: camera x (right), y (down), z (forward) in the ego frame at yaw 0.
        Eigen::Matrix3d base;
        base << 0, 0, 1, -1, 0, 0, 0, -1, 0;
        rotation = Rz(yaw) * Ry(pitch) * Rx(roll) * base;
        const double f = rig.focal_px + rng.Uniform(-3, 3);
        cal.intrinsics << f, 0, rig.cx_px + rng.Uniform(-4, 4), 0, f, rig.cy_px + rng.Uniform(-4, 4), 0, 0, 1;
        cal.width_px = 1600;
        cal.height_px = 900;
      } else {
        rotation = Rz(yaw) * Ry(pitch) * Rx(roll);
      }
      cal.rotation_wxyz = geom::QuaternionWxyz(rotation);
      cal.offset_us = rig.offset_us;
      cal.hz = rig.hz;
      log.sensors.push_back(std::move(cal));
    }
    scenario.logs.push_back(std::move(log));
  }
  return scenario;
}

SynthScene BuildNuScenesScene(const NuScenesScenario& scenario, int scene_index) {
  const NuScenesSynthOptions& options = scenario.options;
  const std::uint64_t seed = options.seed;
  Rng rng(SubSeed(seed, "scene", scene_index));
  SynthScene scene;
  scene.index = scene_index;
  const int num_logs = static_cast<int>(scenario.logs.size());
  scene.log_index = scene_index % num_logs;
  const SynthLog& log = scenario.logs[scene.log_index];
  scene.location_index = scene.log_index % 2;
  const World& world = scenario.worlds[scene.location_index];
  char name[32];
  std::snprintf(name, sizeof name, "scene-%04d", scene_index + 1);
  scene.name = name;
  scene.token = Token(seed, "scene:" + std::to_string(scene_index));
  {
    std::string description = kDescriptionParts[rng.Below(10)];
    description += std::string(", ") + kDescriptionParts[rng.Below(10)];
    if (scene_index % 7 == 5) description = "Night, " + description;
    if (scene_index % 5 == 3) description += ", rain";
    scene.description = description;
  }
  const int num_samples = NumSamples(options, scene_index);
  const double duration_s = num_samples * 0.5 + 0.5;
  EgoPathOptions path_options;
  path_options.speed_mps = rng.Uniform(4.0, 10.0);
  path_options.min_length_m = path_options.speed_mps * duration_s + 100.0;
  scene.path = PlanEgoPath(world, path_options, SubSeed(seed, "path", scene_index));
  ObjectOptions object_options;
  object_options.duration_s = duration_s;
  scene.objects = PlaceObjects(world, scene.path, object_options, SubSeed(seed, "objects", scene_index));
  scene.start_us = log.start_us +
                   static_cast<std::int64_t>(scene_index / num_logs) * kSceneGap_us;

  // Keyframe (LIDAR_TOP) times: 2 Hz with a little jitter, as recorded.
  std::vector<std::int64_t> key_us(num_samples);
  for (int k = 0; k < num_samples; ++k)
    key_us[k] = scene.start_us + 100000 + k * kKeyframeInterval_us + rng.Below(4001) - 2000;
  for (int k = 0; k < num_samples; ++k) {
    SynthSample sample;
    sample.token = Token(seed, "sample:" + std::to_string(scene_index) + ":" + std::to_string(k));
    sample.timestamp_us = key_us[k];
    scene.samples.push_back(std::move(sample));
  }
  for (int k = 0; k < num_samples; ++k) {
    scene.samples[k].prev = k > 0 ? scene.samples[k - 1].token : "";
    scene.samples[k].next = k + 1 < num_samples ? scene.samples[k + 1].token : "";
  }

  // sample_data: per sensor, the keyframes and the sweeps between at the
  // sensor's rate (hz / 2 per 0.5 s interval).
  constexpr std::int64_t kLidarPeriod_us = 50000;
  for (int s = 0; s < static_cast<int>(log.sensors.size()); ++s) {
    const SensorCalibration& cal = log.sensors[s];
    const int per_interval = std::max(1, cal.hz / 2);
    const std::string ext = cal.modality == "camera" ? ".jpg" : cal.modality == "lidar" ? ".pcd.bin" : ".pcd";
    const std::size_t first = scene.sample_data.size();
    for (int k = 0; k < num_samples; ++k) {
      const int steps = k + 1 < num_samples ? per_interval : 1;
      for (int j = 0; j < steps; ++j) {
        SynthSampleData sd;
        sd.sensor = s;
        sd.is_key_frame = j == 0;
        const std::int64_t t0 = key_us[k] + cal.offset_us;
        sd.timestamp_us = j == 0 ? t0 : t0 + (key_us[k + 1] - key_us[k]) * j / per_interval;
        sd.sample_token = scene.samples[j == 0 ? k : k + 1].token;
        // Sweep files only in the window just before the next keyframe.
        if (options.metadata_only) {
          sd.has_file = false;
        } else if (!sd.is_key_frame) {
          const std::int64_t next_key = key_us[k + 1] + cal.offset_us;
          // A quarter period of slack for the keyframes' jitter.
          sd.has_file = !IsRadar(s) && next_key - sd.timestamp_us <=
                                           options.sweep_files * kLidarPeriod_us + kLidarPeriod_us / 4;
        }
        sd.token = Token(seed, "sample_data:" + std::to_string(scene_index) + ":" + cal.channel + ":" +
                                   std::to_string(k) + ":" + std::to_string(j));
        sd.filename = std::string(sd.is_key_frame ? "samples/" : "sweeps/") + cal.channel + "/" +
                      log.logfile + "__" + cal.channel + "__" + std::to_string(sd.timestamp_us) + ext;
        const Pose2 ego = EgoPoseAt(scene.path, PathTime(scene, sd.timestamp_us));
        sd.ego_translation = Vector3d(ego.x_m, ego.y_m, 0.0);
        sd.ego_rotation_wxyz = YawQuaternion(ego.yaw_rad);
        if (sd.is_key_frame && !IsRadar(s))
          scene.samples[k].key_sample_data.push_back(static_cast<int>(scene.sample_data.size()));
        scene.sample_data.push_back(std::move(sd));
      }
    }
    for (std::size_t i = first; i < scene.sample_data.size(); ++i) {
      scene.sample_data[i].prev = i > first ? scene.sample_data[i - 1].token : "";
      scene.sample_data[i].next = i + 1 < scene.sample_data.size() ? scene.sample_data[i + 1].token : "";
    }
  }

  // Annotations at the keyframe time; num_lidar_pts from the sweep written.
  const BeamModel beams = NuScenesBeamModel(options.lidar_rays);
  std::vector<int> instance_of(scene.objects.size(), -1);
  for (int k = 0; k < num_samples; ++k) {
    SynthSample& sample = scene.samples[k];
    const double t = PathTime(scene, sample.timestamp_us);
    sample.boxes = BoxesAt(scene.objects, t);
    const SynthSampleData& lidar_sd = scene.sample_data[sample.key_sample_data[0]];
    BEV_CHECK(lidar_sd.sensor == 0);
    const geom::Rigid3 global_from_lidar = lidar_sd.global_from_ego() * log.sensors[0].ego_from_sensor();
    const Vector3d lidar_origin = global_from_lidar.translation();
    std::vector<Vector3d> points_global;
    if (!options.metadata_only) {
      const std::vector<LidarPoint> sweep = CastSweep(world, sample.boxes, global_from_lidar, beams);
      std::vector<float> xyzir;
      xyzir.reserve(sweep.size() * 5);
      points_global.reserve(sweep.size());
      for (const LidarPoint& p : sweep) {
        const Eigen::Vector3f q = p.point_sensor.cast<float>();
        xyzir.insert(xyzir.end(), {q.x(), q.y(), q.z(), p.intensity, static_cast<float>(p.ring)});
        // Count from what a reader will load: the float32 point, back through
        // the written calibration and ego pose.
        points_global.push_back(global_from_lidar * q.cast<double>());
      }
      scene.lidar_xyzir.push_back(std::move(xyzir));
    }
    for (int i = 0; i < static_cast<int>(scene.objects.size()); ++i) {
      const Box3& box = sample.boxes[i];
      const double distance = (box.center_world.head<2>() - lidar_origin.head<2>()).norm();
      if (distance > options.annotation_range_m) continue;
      const Object& object = scene.objects[i];
      SynthAnnotation ann;
      ann.object_index = i;
      ann.box = box;
      ann.rotation_wxyz = YawQuaternion(box.yaw_rad);
      ann.category = std::string(NuScenesCategory(object.kind));
      ann.attribute_names = AttributesFor(object.kind, object.moving() && t >= object.move_start_s &&
                                                            t < object.move_end_s);
      if (options.metadata_only) {
        // No sweep to count: a solid-angle estimate, and visibility by distance.
        const double d = std::max(distance, 1.0);
        ann.num_lidar_pts = static_cast<int>(std::min(
            5000.0, std::round(4000.0 * (box.length_m + box.width_m) * box.height_m / (d * d))));
        ann.visibility = d < 20 ? 4 : d < 35 ? 3 : d < 50 ? 2 : 1;
      } else {
        // The box as a reader rebuilds it from the written quaternion.
        Box3 written = box;
        written.yaw_rad = 2.0 * std::atan2(ann.rotation_wxyz[3], ann.rotation_wxyz[0]);
        int count = 0;
        for (const Vector3d& p : points_global) count += BoxContains(written, p) ? 1 : 0;
        ann.num_lidar_pts = count;
        ann.visibility = VisibilityBin(VisibleFraction(world, sample.boxes, i, lidar_origin));
      }
      if (instance_of[i] < 0) {
        instance_of[i] = static_cast<int>(scene.instances.size());
        SynthInstance inst;
        inst.token = Token(seed, "instance:" + std::to_string(scene_index) + ":" + std::to_string(i));
        inst.category = ann.category;
        inst.object_index = i;
        scene.instances.push_back(std::move(inst));
      }
      SynthInstance& inst = scene.instances[instance_of[i]];
      ann.instance_token = inst.token;
      ann.token = Token(seed, "sample_annotation:" + std::to_string(scene_index) + ":" +
                                  std::to_string(i) + ":" + std::to_string(k));
      inst.annotation_samples.push_back(k);
      inst.annotation_tokens.push_back(ann.token);
      sample.annotations.push_back(std::move(ann));
    }
  }
  // Instance chains: prev / next over the samples where the object was annotated.
  for (SynthSample& sample : scene.samples)
    for (SynthAnnotation& ann : sample.annotations) {
      const SynthInstance& inst = scene.instances[instance_of[ann.object_index]];
      const auto it = std::find(inst.annotation_tokens.begin(), inst.annotation_tokens.end(), ann.token);
      const std::size_t pos = static_cast<std::size_t>(it - inst.annotation_tokens.begin());
      ann.prev = pos > 0 ? inst.annotation_tokens[pos - 1] : "";
      ann.next = pos + 1 < inst.annotation_tokens.size() ? inst.annotation_tokens[pos + 1] : "";
    }
  return scene;
}

namespace {

void WriteVector(JsonStreamWriter& w, std::string_view key, const Vector3d& v) {
  w.Key(key);
  w.Floats({v.x(), v.y(), v.z()});
}

void WriteQuaternion(JsonStreamWriter& w, const std::array<double, 4>& q) {
  w.Key("rotation");
  w.Floats(q);
}

// maps/expansion/<location>.json: every polygon and line gets its own nodes.
// Layers as in the real map expansion (formats.md): the world's features, its
// road map (road_segment, road_block, lane, stop_line; road_divider and
// lane_divider lines); 1.0 lacks the version key and the lane graph tables.
std::int64_t WriteMapExpansion(const std::filesystem::path& path, const World& world,
                               const std::string& location, const std::string& map_version,
                               std::uint64_t seed) {
  JsonStreamWriter w(path);
  w.compact = true;
  const RoadMap& road = world.road_map;
  auto token = [&](std::string_view kind, std::size_t i) {
    return Token(seed, std::string(kind) + ":" + location + ":" + std::to_string(i));
  };
  // Polygons in table order: features, segments, blocks, lanes, stop lines.
  std::vector<const geom::Polygon2*> polygons;
  for (const MapFeature& f : world.features) polygons.push_back(&f.polygon);
  const std::size_t first_segment = polygons.size();
  for (const RoadSegment& s : road.segments) polygons.push_back(&s.polygon);
  const std::size_t first_block = polygons.size();
  for (const RoadBlock& b : road.blocks) polygons.push_back(&b.polygon);
  const std::size_t first_lane = polygons.size();
  for (const Lane& l : road.lanes) polygons.push_back(&l.polygon);
  const std::size_t first_stop = polygons.size();
  for (const StopLine& s : road.stop_lines) polygons.push_back(&s.polygon);
  std::vector<const std::vector<geom::Point2>*> lines;  // road dividers, then lane dividers
  for (const Divider& d : road.road_dividers) lines.push_back(&d.points);
  for (const Divider& d : road.lane_dividers) lines.push_back(&d.points);

  w.BeginObject();
  if (map_version != "1.0") w.Field("version", map_version);
  w.Key("node");
  w.BeginArray();
  int node_count = 0;
  auto emit_nodes = [&](std::span<const geom::Point2> points) {
    for (const auto& p : points) {
      w.BeginObject();
      w.Field("token", token("node", node_count++));
      w.FieldFloat("x", p.x());
      w.FieldFloat("y", p.y());
      w.EndObject();
    }
  };
  for (const geom::Polygon2* polygon : polygons) {
    emit_nodes(polygon->exterior);
    for (const auto& hole : polygon->holes) emit_nodes(hole);
  }
  for (const auto* line : lines) emit_nodes(*line);
  w.EndArray();
  // The same walk again hands out the same node numbers.
  node_count = 0;
  auto node_tokens = [&](std::size_t n) {
    std::vector<std::string> tokens;
    for (std::size_t i = 0; i < n; ++i) tokens.push_back(token("node", node_count++));
    return tokens;
  };
  w.Key("polygon");
  w.BeginArray();
  for (std::size_t i = 0; i < polygons.size(); ++i) {
    w.BeginObject();
    w.Field("token", token("polygon", i));
    w.Key("exterior_node_tokens");
    w.Strings(node_tokens(polygons[i]->exterior.size()));
    w.Key("holes");
    w.BeginArray();
    for (const auto& hole : polygons[i]->holes) {
      w.BeginObject();
      w.Key("node_tokens");
      w.Strings(node_tokens(hole.size()));
      w.EndObject();
    }
    w.EndArray();
    w.EndObject();
  }
  w.EndArray();
  std::vector<std::vector<std::string>> line_nodes;
  w.Key("line");
  w.BeginArray();
  for (std::size_t i = 0; i < lines.size(); ++i) {
    line_nodes.push_back(node_tokens(lines[i]->size()));
    w.BeginObject();
    w.Field("token", token("line", i));
    w.Key("node_tokens");
    w.Strings(line_nodes.back());
    w.EndObject();
  }
  w.EndArray();

  // drivable_area records of up to two polygons each, like the real ones' lists.
  std::vector<std::string> drivable_records;
  std::vector<std::size_t> drivable_record_of(world.features.size(), 0);
  w.Key("drivable_area");
  w.BeginArray();
  {
    std::vector<std::string> pending;
    auto flush = [&] {
      if (pending.empty()) return;
      drivable_records.push_back(token("drivable_area", drivable_records.size()));
      w.BeginObject();
      w.Field("token", drivable_records.back());
      w.Key("polygon_tokens");
      w.Strings(pending);
      w.EndObject();
      pending.clear();
    };
    for (std::size_t i = 0; i < world.features.size(); ++i) {
      if (world.features[i].layer != MapLayer::kDrivableArea) continue;
      drivable_record_of[i] = drivable_records.size();
      pending.push_back(token("polygon", i));
      if (pending.size() == 2) flush();
    }
    flush();
  }
  w.EndArray();
  w.Key("road_segment");
  w.BeginArray();
  for (std::size_t i = 0; i < road.segments.size(); ++i) {
    w.BeginObject();
    w.Field("token", token("road_segment", i));
    w.Field("polygon_token", token("polygon", first_segment + i));
    w.FieldBool("is_intersection", road.segments[i].is_intersection);
    const int f = road.segments[i].drivable_feature;
    w.Field("drivable_area_token", f < 0 ? std::string() : drivable_records[drivable_record_of[f]]);
    w.EndObject();
  }
  w.EndArray();
  auto segment_token = [&](int s) { return s < 0 ? std::string() : token("road_segment", s); };
  w.Key("road_block");
  w.BeginArray();
  for (std::size_t i = 0; i < road.blocks.size(); ++i) {
    w.BeginObject();
    w.Field("token", token("road_block", i));
    w.Field("polygon_token", token("polygon", first_block + i));
    w.Field("from_edge_line_token", "");
    w.Field("to_edge_line_token", "");
    w.Field("road_segment_token", segment_token(road.blocks[i].segment));
    w.EndObject();
  }
  w.EndArray();
  w.Key("lane");
  w.BeginArray();
  for (std::size_t i = 0; i < road.lanes.size(); ++i) {
    w.BeginObject();
    w.Field("token", token("lane", i));
    w.Field("polygon_token", token("polygon", first_lane + i));
    w.Field("lane_type", "CAR");
    w.Field("from_edge_line_token", "");
    w.Field("to_edge_line_token", "");
    for (const char* key : {"left_lane_divider_segments", "right_lane_divider_segments"}) {
      w.Key(key);
      w.BeginArray();
      w.EndArray();
    }
    w.EndObject();
  }
  w.EndArray();
  // Polygon layers of the world's features, numbered within their layer.
  auto polygon_layer = [&](const char* key, MapLayer layer, auto&& extra) {
    w.Key(key);
    w.BeginArray();
    std::size_t n = 0;
    for (std::size_t i = 0; i < world.features.size(); ++i) {
      if (world.features[i].layer != layer) continue;
      w.BeginObject();
      w.Field("token", token(key, n));
      w.Field("polygon_token", token("polygon", i));
      extra(n);
      w.EndObject();
      ++n;
    }
    w.EndArray();
  };
  polygon_layer("ped_crossing", MapLayer::kPedCrossing, [&](std::size_t n) {
    // The valid crossings come first, in the road map's order; the bow-tie has none.
    const int s = n < road.crossing_segment.size() ? road.crossing_segment[n] : -1;
    w.Field("road_segment_token", segment_token(s));
  });
  polygon_layer("walkway", MapLayer::kWalkway, [](std::size_t) {});
  w.Key("stop_line");
  w.BeginArray();
  for (std::size_t i = 0; i < road.stop_lines.size(); ++i) {
    const StopLine& s = road.stop_lines[i];
    w.BeginObject();
    w.Field("token", token("stop_line", i));
    w.Field("polygon_token", token("polygon", first_stop + i));
    w.Field("stop_line_type", StopLineTypeName(s.type));
    std::vector<std::string> crossings;
    if (s.crossing >= 0) crossings.push_back(token("ped_crossing", s.crossing));
    w.Key("ped_crossing_tokens");
    w.Strings(crossings);
    w.Key("traffic_light_tokens");
    w.Strings(std::vector<std::string>{});
    w.Field("road_block_token", s.block < 0 ? std::string() : token("road_block", s.block));
    w.EndObject();
  }
  w.EndArray();
  polygon_layer("carpark_area", MapLayer::kCarpark, [](std::size_t) {});
  w.Key("road_divider");
  w.BeginArray();
  for (std::size_t i = 0; i < road.road_dividers.size(); ++i) {
    w.BeginObject();
    w.Field("token", token("road_divider", i));
    w.Field("line_token", token("line", i));
    w.Field("road_segment_token", segment_token(road.road_dividers[i].segment));
    w.EndObject();
  }
  w.EndArray();
  w.Key("lane_divider");
  w.BeginArray();
  for (std::size_t i = 0; i < road.lane_dividers.size(); ++i) {
    const std::size_t line = road.road_dividers.size() + i;
    w.BeginObject();
    w.Field("token", token("lane_divider", i));
    w.Field("line_token", token("line", line));
    // The kerb-side edge of a driving lane: a solid line at every node.
    w.Key("lane_divider_segments");
    w.BeginArray();
    for (const std::string& node : line_nodes[line]) {
      w.BeginObject();
      w.Field("node_token", node);
      w.Field("segment_type", "SINGLE_SOLID_WHITE");
      w.EndObject();
    }
    w.EndArray();
    w.EndObject();
  }
  w.EndArray();
  w.Key("traffic_light");
  w.BeginArray();
  w.EndArray();
  w.Key("canvas_edge");
  w.Floats({std::ceil(world.max_m.x() + 50.0), std::ceil(world.max_m.y() + 50.0)});
  if (map_version != "1.0") {
    w.Key("lane_connector");
    w.BeginArray();
    w.EndArray();
    for (const char* dict : {"arcline_path_3", "connectivity"}) {
      w.Key(dict);
      w.BeginObject();
      w.EndObject();
    }
  }
  w.EndObject();
  return static_cast<std::int64_t>(w.Finish());
}

void WriteRing(JsonStreamWriter& w, const geom::Ring& ring) {
  w.BeginArray();
  for (const auto& p : ring) w.Floats({p.x(), p.y()});
  w.EndArray();
}

void WriteBox(JsonStreamWriter& w, const Box3& box) {
  WriteVector(w, "center", box.center_world);
  w.FieldFloat("yaw_rad", box.yaw_rad);
  w.Key("size_lwh");
  w.Floats({box.length_m, box.width_m, box.height_m});
}

}  // namespace

NuScenesSynthReport WriteNuScenesDataset(const NuScenesSynthOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  const NuScenesScenario scenario = BuildNuScenesScenario(options);
  const std::filesystem::path root = options.output_dir;
  const std::filesystem::path tables = root / options.version;
  std::filesystem::create_directories(tables);
  NuScenesSynthReport report;
  auto table = [&](const char* name) {
    auto w = std::make_unique<JsonStreamWriter>(tables / (std::string(name) + ".json"));
    w->BeginArray();
    return w;
  };
  auto finish = [&](JsonStreamWriter& w) {
    w.EndArray();
    report.bytes += static_cast<std::int64_t>(w.Finish());
    ++report.files;
  };
  auto scene_w = table("scene"), sample_w = table("sample"), sd_w = table("sample_data"),
       ego_w = table("ego_pose"), ann_w = table("sample_annotation"), inst_w = table("instance");
  auto attribute_token = [&](const std::string& name) { return Token(options.seed, "attribute:" + name); };
  auto category_token = [&](const std::string& name) { return Token(options.seed, "category:" + name); };

  std::vector<MapRaster> rasters;
  if (!options.metadata_only)
    for (const World& world : scenario.worlds) rasters.push_back(RasterizeWorld(world));

  std::unique_ptr<JsonStreamWriter> truth =
      std::make_unique<JsonStreamWriter>(root / "synth-truth.json");
  truth->compact = true;
  truth->BeginObject();
  truth->Field("generator", "bevforge synth nuscenes");
  truth->Field("seed", static_cast<std::int64_t>(options.seed));
  truth->Key("scenes");
  truth->BeginArray();

  const int num_scenes = NumScenes(options);
  for (int i = 0; i < num_scenes; ++i) {
    const SynthScene scene = BuildNuScenesScene(scenario, i);
    const SynthLog& log = scenario.logs[scene.log_index];
    ++report.scenes;
    report.samples += static_cast<int>(scene.samples.size());
    {
      JsonStreamWriter& w = *scene_w;
      w.BeginObject();
      w.Field("token", scene.token);
      w.Field("log_token", log.token);
      w.Field("nbr_samples", static_cast<int>(scene.samples.size()));
      w.Field("first_sample_token", scene.samples.front().token);
      w.Field("last_sample_token", scene.samples.back().token);
      w.Field("name", scene.name);
      w.Field("description", scene.description);
      w.EndObject();
    }
    for (const SynthSample& sample : scene.samples) {
      JsonStreamWriter& w = *sample_w;
      w.BeginObject();
      w.Field("token", sample.token);
      w.Field("timestamp", sample.timestamp_us);
      w.Field("prev", sample.prev);
      w.Field("next", sample.next);
      w.Field("scene_token", scene.token);
      w.EndObject();
    }
    for (const SynthSampleData& sd : scene.sample_data) {
      const SensorCalibration& cal = log.sensors[sd.sensor];
      JsonStreamWriter& w = *sd_w;
      w.BeginObject();
      w.Field("token", sd.token);
      w.Field("sample_token", sd.sample_token);
      w.Field("ego_pose_token", sd.token);
      w.Field("calibrated_sensor_token", cal.token);
      w.Field("timestamp", sd.timestamp_us);
      w.Field("fileformat", cal.modality == "camera" ? "jpg" : "pcd");
      w.FieldBool("is_key_frame", sd.is_key_frame);
      w.Field("height", cal.height_px);
      w.Field("width", cal.width_px);
      w.Field("filename", sd.filename);
      w.Field("prev", sd.prev);
      w.Field("next", sd.next);
      w.EndObject();
      JsonStreamWriter& e = *ego_w;
      e.BeginObject();
      e.Field("token", sd.token);
      e.Field("timestamp", sd.timestamp_us);
      WriteQuaternion(e, sd.ego_rotation_wxyz);
      WriteVector(e, "translation", sd.ego_translation);
      e.EndObject();
      ++report.sample_data;
    }
    for (const SynthSample& sample : scene.samples)
      for (const SynthAnnotation& ann : sample.annotations) {
        JsonStreamWriter& w = *ann_w;
        w.BeginObject();
        w.Field("token", ann.token);
        w.Field("sample_token", sample.token);
        w.Field("instance_token", ann.instance_token);
        w.Field("visibility_token", std::to_string(ann.visibility));
        std::vector<std::string> attrs;
        for (const std::string& name : ann.attribute_names) attrs.push_back(attribute_token(name));
        w.Key("attribute_tokens");
        w.Strings(attrs);
        WriteVector(w, "translation", ann.box.center_world);
        w.Key("size");
        w.Floats({ann.box.width_m, ann.box.length_m, ann.box.height_m});
        WriteQuaternion(w, ann.rotation_wxyz);
        w.Field("prev", ann.prev);
        w.Field("next", ann.next);
        w.Field("num_lidar_pts", ann.num_lidar_pts);
        w.Field("num_radar_pts", 0);
        w.EndObject();
        ++report.annotations;
      }
    for (const SynthInstance& inst : scene.instances) {
      JsonStreamWriter& w = *inst_w;
      w.BeginObject();
      w.Field("token", inst.token);
      w.Field("category_token", category_token(inst.category));
      w.Field("nbr_annotations", static_cast<int>(inst.annotation_tokens.size()));
      w.Field("first_annotation_token", inst.annotation_tokens.front());
      w.Field("last_annotation_token", inst.annotation_tokens.back());
      w.EndObject();
    }

    if (!options.metadata_only) {
      for (std::size_t k = 0; k < scene.samples.size(); ++k) {
        const SynthSample& sample = scene.samples[k];
        for (const int index : sample.key_sample_data) {
          const SynthSampleData& sd = scene.sample_data[index];
          const SensorCalibration& cal = log.sensors[sd.sensor];
          if (cal.modality == "lidar") {
            const std::vector<float>& xyzir = scene.lidar_xyzir[k];
            static_assert(std::endian::native == std::endian::little, "pcd.bin is little-endian");
            report.bytes += WriteBlob(root / sd.filename, xyzir.data(), xyzir.size() * sizeof(float));
          } else {
            const geom::Rigid3 world_from_camera = sd.global_from_ego() * cal.ego_from_sensor();
            const std::vector<std::uint8_t> rgb = RenderCamera(
                rasters[scene.location_index], world_from_camera, cal.intrinsics, cal.width_px, cal.height_px);
            const std::vector<std::uint8_t> jpeg =
                imageio::EncodeJpegRgb(rgb, cal.width_px, cal.height_px, options.jpeg_quality);
            report.bytes += WriteBlob(root / sd.filename, jpeg.data(), jpeg.size());
          }
          ++report.files;
        }
      }
    }

    // The sweeps' files (sweep_files): LiDAR cast against the objects at the
    // sweep's own time, camera images rendered from its own ego pose.
    if (!options.metadata_only) {
      const World& world = scenario.worlds[scene.location_index];
      const BeamModel beams = NuScenesBeamModel(options.lidar_rays);
      for (const SynthSampleData& sd : scene.sample_data) {
        if (sd.is_key_frame || !sd.has_file) continue;
        const SensorCalibration& cal = log.sensors[sd.sensor];
        const geom::Rigid3 world_from_sensor = sd.global_from_ego() * cal.ego_from_sensor();
        if (cal.modality == "lidar") {
          const std::vector<Box3> boxes = BoxesAt(scene.objects, PathTime(scene, sd.timestamp_us));
          std::vector<float> xyzir;
          for (const LidarPoint& p : CastSweep(world, boxes, world_from_sensor, beams)) {
            const Eigen::Vector3f q = p.point_sensor.cast<float>();
            xyzir.insert(xyzir.end(), {q.x(), q.y(), q.z(), p.intensity, static_cast<float>(p.ring)});
          }
          report.bytes += WriteBlob(root / sd.filename, xyzir.data(), xyzir.size() * sizeof(float));
        } else {
          const std::vector<std::uint8_t> rgb = RenderCamera(
              rasters[scene.location_index], world_from_sensor, cal.intrinsics, cal.width_px, cal.height_px);
          const std::vector<std::uint8_t> jpeg =
              imageio::EncodeJpegRgb(rgb, cal.width_px, cal.height_px, options.jpeg_quality);
          report.bytes += WriteBlob(root / sd.filename, jpeg.data(), jpeg.size());
        }
        ++report.files;
      }
    }

    // Ground truth for tests: every object at every sample, annotated or not.
    JsonStreamWriter& t = *truth;
    t.BeginObject();
    t.Field("token", scene.token);
    t.Field("name", scene.name);
    t.Field("location", scenario.locations[scene.location_index]);
    t.Key("objects");
    t.BeginArray();
    for (const Object& o : scene.objects) {
      t.BeginObject();
      t.Field("nuscenes_category", NuScenesCategory(o.kind));
      t.Field("argoverse_class", ArgoverseClass(o.kind));
      t.FieldBool("moving", o.moving());
      t.EndObject();
    }
    t.EndArray();
    if (!options.metadata_only) {
      t.Key("samples");
      t.BeginArray();
      for (const SynthSample& sample : scene.samples) {
        t.BeginObject();
        t.Field("token", sample.token);
        t.Field("timestamp_us", sample.timestamp_us);
        t.Key("boxes");
        t.BeginArray();
        for (std::size_t b = 0; b < sample.boxes.size(); ++b) {
          t.BeginObject();
          t.Field("object_index", static_cast<int>(b));
          WriteBox(t, sample.boxes[b]);
          std::string token;
          for (const SynthAnnotation& ann : sample.annotations)
            if (ann.object_index == static_cast<int>(b)) token = ann.token;
          t.Field("annotation_token", token);
          t.EndObject();
        }
        t.EndArray();
        t.EndObject();
      }
      t.EndArray();
    }
    t.EndObject();
  }
  for (auto* w : {scene_w.get(), sample_w.get(), sd_w.get(), ego_w.get(), ann_w.get(), inst_w.get()})
    finish(*w);

  // The small tables.
  {
    auto w = table("attribute");
    for (const auto& [name, description] : kAttributes) {
      w->BeginObject();
      w->Field("token", attribute_token(name));
      w->Field("name", name);
      w->Field("description", description);
      w->EndObject();
    }
    finish(*w);
  }
  {
    auto w = table("category");
    for (const CategoryRow& row : kCategories) {
      w->BeginObject();
      w->Field("token", category_token(row.name));
      w->Field("name", row.name);
      w->Field("description", row.description);
      w->Field("index", row.index);
      w->EndObject();
    }
    finish(*w);
  }
  {
    auto w = table("visibility");
    const char* levels[] = {"v0-40", "v40-60", "v60-80", "v80-100"};
    const char* ranges[] = {"0 and 40%", "40 and 60%", "60 and 80%", "80 and 100%"};
    for (int v = 0; v < 4; ++v) {
      w->BeginObject();
      w->Field("description", std::string("visibility of whole object is between ") + ranges[v]);
      w->Field("token", std::to_string(v + 1));
      w->Field("level", levels[v]);
      w->EndObject();
    }
    finish(*w);
  }
  {
    auto w = table("sensor");
    for (const SensorCalibration& cal : scenario.logs[0].sensors) {
      w->BeginObject();
      w->Field("token", cal.sensor_token);
      w->Field("channel", cal.channel);
      w->Field("modality", cal.modality);
      w->EndObject();
    }
    finish(*w);
  }
  {
    auto w = table("calibrated_sensor");
    for (const SynthLog& log : scenario.logs)
      for (const SensorCalibration& cal : log.sensors) {
        w->BeginObject();
        w->Field("token", cal.token);
        w->Field("sensor_token", cal.sensor_token);
        WriteVector(*w, "translation", cal.translation);
        WriteQuaternion(*w, cal.rotation_wxyz);
        w->Key("camera_intrinsic");
        w->BeginArray();
        if (cal.modality == "camera")
          for (int r = 0; r < 3; ++r)
            w->Floats({cal.intrinsics(r, 0), cal.intrinsics(r, 1), cal.intrinsics(r, 2)});
        w->EndArray();
        w->EndObject();
      }
    finish(*w);
  }
  {
    auto w = table("log");
    for (const SynthLog& log : scenario.logs) {
      w->BeginObject();
      w->Field("token", log.token);
      w->Field("logfile", log.logfile);
      w->Field("vehicle", log.vehicle);
      w->Field("date_captured", log.date_captured);
      w->Field("location", log.location);
      w->EndObject();
    }
    finish(*w);
  }
  {
    auto w = table("map");
    for (std::size_t l = 0; l < scenario.locations.size(); ++l) {
      std::vector<std::string> log_tokens;
      for (const SynthLog& log : scenario.logs)
        if (log.location == scenario.locations[l]) log_tokens.push_back(log.token);
      w->BeginObject();
      w->Field("category", "semantic_prior");
      w->Field("token", scenario.map_tokens[l]);
      w->Field("filename", "maps/" + scenario.map_tokens[l] + ".png");
      w->Key("log_tokens");
      w->Strings(log_tokens);
      w->EndObject();
    }
    finish(*w);
  }

  // Vector maps, and (with blobs) the raster prior maps the devkit insists on.
  for (std::size_t l = 0; l < scenario.locations.size(); ++l) {
    report.bytes += WriteMapExpansion(root / "maps" / "expansion" / (scenario.locations[l] + ".json"),
                                      scenario.worlds[l], scenario.locations[l], options.map_version,
                                      options.seed);
    ++report.files;
    if (!options.metadata_only) {
      // 10 m per pixel, drivable = 1; a stand-in for the semantic prior png.
      const MapRaster& raster = rasters[l];
      const int cols = raster.cols / 20, rows = raster.rows / 20;
      std::vector<std::uint16_t> pixels(static_cast<std::size_t>(cols) * rows);
      for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c)
          pixels[static_cast<std::size_t>(r) * cols + c] =
              raster.cls[static_cast<std::size_t>(r * 20 + 10) * raster.cols + c * 20 + 10] == 1;
      const std::vector<std::uint8_t> png = imageio::EncodePng16(pixels, cols, rows);
      report.bytes += WriteBlob(root / "maps" / (scenario.map_tokens[l] + ".png"), png.data(), png.size());
      ++report.files;
    }
  }

  // Truth: the worlds.
  truth->EndArray();
  truth->Key("locations");
  truth->BeginArray();
  for (std::size_t l = 0; l < scenario.locations.size(); ++l) {
    const World& world = scenario.worlds[l];
    JsonStreamWriter& t = *truth;
    t.BeginObject();
    t.Field("location", scenario.locations[l]);
    t.Key("features");
    t.BeginArray();
    for (const MapFeature& f : world.features) {
      t.BeginObject();
      t.Field("layer", MapLayerName(f.layer));
      t.FieldBool("valid", f.valid);
      t.Key("exterior");
      WriteRing(t, f.polygon.exterior);
      t.Key("holes");
      t.BeginArray();
      for (const auto& hole : f.polygon.holes) WriteRing(t, hole);
      t.EndArray();
      t.EndObject();
    }
    t.EndArray();
    t.Key("buildings");
    t.BeginArray();
    for (const Building& b : world.buildings) {
      t.BeginObject();
      t.Key("footprint");
      WriteRing(t, b.footprint);
      t.FieldFloat("height_m", b.height_m);
      t.EndObject();
    }
    t.EndArray();
    t.EndObject();
  }
  truth->EndArray();
  truth->EndObject();
  report.bytes += static_cast<std::int64_t>(truth->Finish());
  ++report.files;
  report.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return report;
}

}  // namespace bev::synth
