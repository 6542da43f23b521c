#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "geom/pose.h"
#include "synth/world.h"

namespace bev::synth {

// A synthetic nuScenes v1.0 dataroot (formats.md): 13 tables under
// OUT/<version>/, keyframe blobs under OUT/samples/, vector maps under
// OUT/maps/expansion/, and OUT/synth-truth.json with the geometry it was made
// from (outside the dataset proper). Deterministic: same options, same bytes.

enum class NuScenesScale {
  kCustom,    // num_scenes x samples_per_scene
  kMini,      // 10 scenes, 404 samples (v1.0-mini)
  kTrainval,  // 850 scenes, 34,149 samples (v1.0-trainval)
};

struct NuScenesSynthOptions {
  std::filesystem::path output_dir;
  std::string version = "v1.0-mini";  // the table folder name
  NuScenesScale scale = NuScenesScale::kCustom;
  int num_scenes = 2;
  int samples_per_scene = 10;
  std::uint64_t seed = 0;
  std::string map_version = "1.3";  // "1.0" writes the map expansion without its version key
  // Tables only, no blobs, plus the 5 radars' records. num_lidar_pts and
  // visibility are then estimated from distance and size instead of cast.
  bool metadata_only = false;
  // The tables always hold the non-keyframe sweeps as recorded (LIDAR_TOP
  // 20 Hz, cameras 12 Hz, is_key_frame false, in the sensors' prev/next
  // chains, files under sweeps/). Files are written (unless metadata-only)
  // for the last `sweep_files` LIDAR_TOP sweeps before each keyframe and the
  // camera sweeps within those sweep_files x 50 ms; the other sweeps' files
  // are absent, as in a download without sweeps/ (9 writes every LiDAR sweep).
  // Each LiDAR sweep file is ~0.7 MB and a camera sweep image ~0.1 MB but
  // costs a render: the default 1 writes one LiDAR sweep (50 ms before the
  // keyframe) and no camera sweep (the nearest is 83 ms before); 2 adds one
  // image per camera.
  int sweep_files = 1;
  int lidar_rays = 34816;  // rays per LIDAR_TOP sweep (32 beams); returns are fewer
  double annotation_range_m = 60.0;  // objects within this distance of the ego are annotated
  int jpeg_quality = 80;
};

// Scenes and samples per scene that `options` asks for (scale presets applied).
int NumScenes(const NuScenesSynthOptions& options);
int NumSamples(const NuScenesSynthOptions& options, int scene_index);

// Calibration of one sensor in one log. Ego frame: x forward, y left, z up.
// Cameras: x right, y down, z forward. LIDAR_TOP: x right, y forward, z up
// (mounted at yaw -90 deg, like the real car's).
struct SensorCalibration {
  std::string channel;   // CAM_FRONT, ..., LIDAR_TOP, RADAR_FRONT, ...
  std::string modality;  // camera | lidar | radar
  std::string sensor_token;
  std::string token;     // calibrated_sensor token
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // ego frame, as written
  std::array<double, 4> rotation_wxyz = {1, 0, 0, 0};     // sensor -> ego, as written
  Eigen::Matrix3d intrinsics = Eigen::Matrix3d::Identity();  // cameras only
  int width_px = 0, height_px = 0;
  std::int64_t offset_us = 0;  // capture time relative to the LIDAR_TOP keyframe
  int hz = 0;                  // sweep rate (metadata-only sweeps)
  geom::Rigid3 ego_from_sensor() const { return geom::MakeRigid3(rotation_wxyz, translation); }
};

struct SynthLog {
  std::string token, logfile, vehicle, date_captured, location;
  std::int64_t start_us = 0;  // first scene's path time 0
  std::vector<SensorCalibration> sensors;  // LIDAR_TOP, then the 6 cameras, then radars
};

// One sample_data record with its own ego pose (token shared, as in nuScenes).
struct SynthSampleData {
  std::string token;
  std::string sample_token;
  int sensor = 0;  // index into the log's sensors
  std::int64_t timestamp_us = 0;
  bool is_key_frame = true;
  bool has_file = true;  // its blob is written (see sweep_files)
  std::string filename;
  std::string prev, next;
  std::array<double, 4> ego_rotation_wxyz = {1, 0, 0, 0};  // global_from_ego, as written
  Eigen::Vector3d ego_translation = Eigen::Vector3d::Zero();
  geom::Rigid3 global_from_ego() const { return geom::MakeRigid3(ego_rotation_wxyz, ego_translation); }
};

struct SynthAnnotation {
  std::string token, instance_token;
  int object_index = 0;  // into the scene's objects
  Box3 box;              // at the sample (LIDAR_TOP) time
  std::array<double, 4> rotation_wxyz = {1, 0, 0, 0};  // yaw-only, as written
  std::string category;
  std::vector<std::string> attribute_names;
  int num_lidar_pts = 0;  // points of the written sweep inside the box
  int visibility = 4;     // "1".."4"
  std::string prev, next;
};

struct SynthSample {
  std::string token;
  std::int64_t timestamp_us = 0;  // = its LIDAR_TOP keyframe
  std::string prev, next;
  std::vector<int> key_sample_data;  // indices into the scene's sample_data: LIDAR_TOP, cameras
  std::vector<Box3> boxes;           // every object of the scene at this time
  std::vector<SynthAnnotation> annotations;
};

struct SynthInstance {
  std::string token, category;
  int object_index = 0;
  std::vector<int> annotation_samples;  // sample index of each annotation, in order
  std::vector<std::string> annotation_tokens;
};

struct SynthScene {
  int index = 0;
  std::string token, name, description;
  int log_index = 0;
  int location_index = 0;
  std::int64_t start_us = 0;  // path time 0
  EgoPath path;
  std::vector<Object> objects;
  std::vector<SynthSample> samples;
  std::vector<SynthSampleData> sample_data;
  std::vector<SynthInstance> instances;
  // The LIDAR_TOP sweep of each sample as written: float32 x, y, z,
  // intensity, ring in the LIDAR_TOP frame (empty when metadata-only).
  std::vector<std::vector<float>> lidar_xyzir;
};

// Everything except the scenes, which are built one at a time.
struct NuScenesScenario {
  NuScenesSynthOptions options;
  std::vector<std::string> locations;  // boston-seaport, singapore-onenorth
  std::vector<std::string> map_tokens;  // per location
  std::vector<World> worlds;            // per location
  std::vector<SynthLog> logs;
};

NuScenesScenario BuildNuScenesScenario(const NuScenesSynthOptions& options);
// Scene `scene_index` in full: path, objects, samples, sample_data, annotations
// (with num_lidar_pts counted from its cast sweeps unless metadata-only).
SynthScene BuildNuScenesScene(const NuScenesScenario& scenario, int scene_index);

struct NuScenesSynthReport {
  int scenes = 0;
  int samples = 0;
  std::int64_t sample_data = 0;
  std::int64_t annotations = 0;
  std::int64_t files = 0;
  std::int64_t bytes = 0;
  double seconds = 0.0;
};

// Writes the dataset under options.output_dir (created; existing files of the
// same names are replaced). Throws std::runtime_error on I/O failure.
NuScenesSynthReport WriteNuScenesDataset(const NuScenesSynthOptions& options);

}  // namespace bev::synth
