#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "dataset/nuscenes/token.h"

namespace bev::dataset::nuscenes {

// The nuScenes v1.0 tables (formats.md) in compact form: tokens as 16 bytes,
// foreign keys resolved to indices into the owning vector (kNone where the
// table has ""), only the fields bevforge uses. Quaternions are [w, x, y, z];
// translations metres; timestamps µs.

struct Sensor {
  Token token;
  std::string channel;   // CAM_FRONT, LIDAR_TOP, RADAR_FRONT, ...
  std::string modality;  // camera | lidar | radar
};

// Sensor -> ego body frame.
struct CalibratedSensor {
  Token token;
  Index sensor = kNone;
  std::array<double, 3> translation{};
  std::array<double, 4> rotation_wxyz{1, 0, 0, 0};
  bool has_intrinsics = false;              // false: non-camera (empty list)
  std::array<double, 9> intrinsics_rowmajor{};  // 3x3 camera matrix
};

// Ego body -> global frame.
struct EgoPose {
  std::int64_t timestamp_us = 0;
  std::array<double, 3> translation{};
  std::array<double, 4> rotation_wxyz{1, 0, 0, 0};
};

struct Log {
  Token token;
  std::string logfile;
  std::string location;  // boston-seaport, singapore-onenorth, ...
};

struct Scene {
  Token token;
  std::string name;         // scene-0061
  std::string description;  // free text ("rain", "night" ...)
  Index log = kNone;
  Index first_sample = kNone;
  Index last_sample = kNone;
  int nbr_samples = 0;
  std::vector<Index> samples;  // built: first_sample, next, ..., last_sample
};

struct Category {
  Token token;
  std::string name;  // vehicle.car, human.pedestrian.adult, ...
  int class_index = -1;  // into dataset::kNuScenesClasses, -1 = unmapped
};

struct Instance {
  Token token;
  Index category = kNone;
};

// A keyframe.
struct SampleRecord {
  Token token;
  std::int64_t timestamp_us = 0;
  Index scene = kNone;
  Index prev = kNone;
  Index next = kNone;
  // Built indices: this sample's keyframe sample_data per sensor channel
  // (index into Tables::sensors, kNone if the sample has none), and its
  // annotations in file order.
  std::vector<Index> data_by_sensor;
  std::vector<Index> annotations;
};

struct SampleData {
  Token token;
  Index sample = kNone;
  Index ego_pose = kNone;
  Index calibrated_sensor = kNone;
  Index sensor = kNone;  // via calibrated_sensor, for convenience
  Index prev = kNone;    // kNone at the start of the chain or if prev was dropped
  std::int64_t timestamp_us = 0;
  std::uint32_t filename_offset = 0;  // into Tables::filename_pool
  std::uint32_t filename_size = 0;
  std::uint16_t width_px = 0;
  std::uint16_t height_px = 0;
  bool is_key_frame = false;
};

struct Annotation {
  Token token;
  Index sample = kNone;
  Index instance = kNone;
  Index category = kNone;  // via instance
  Index prev = kNone;
  Index next = kNone;
  std::array<double, 3> translation{};  // box centre, global frame
  std::array<double, 3> size_wlh{};     // width, length, height
  std::array<double, 4> rotation_wxyz{1, 0, 0, 0};
  std::int32_t num_lidar_pts = 0;
  std::int32_t num_radar_pts = 0;
  std::uint8_t visibility_bin = 0;  // 1..4, 0 = not annotated
};

struct Tables;

// Which records LoadTables keeps. Records that are dropped are still parsed
// and their tokens still resolve (no false "dangling" errors).
struct LoadOptions {
  // Empty: every scene. Otherwise only these scenes (by name) are selected:
  // sample_data and annotations of other scenes are not kept, and their
  // samples have empty built indices. An unknown name is an InputError.
  std::vector<std::string> scene_names;
  // Camera sweeps (non-keyframe images, ~1.2 M in trainval) are not needed to
  // label keyframes; keep them only when asked.
  bool keep_camera_sweeps = false;
  // RADAR_* readings are never used by the label code.
  bool keep_radar = false;
  // Work to overlap with the parse of the three large tables (sample_data,
  // sample_annotation, ego_pose: most of the load), on the calling thread
  // while workers parse two of them. It runs once the small tables are read
  // and the scenes selected, and may read those (sensors, logs, scenes,
  // samples, selected_scenes) but nothing the large tables fill. Its
  // exception is rethrown after any of the large tables'.
  std::function<void(const Tables&)> alongside_large_tables;
};

struct Tables {
  std::filesystem::path dataroot;
  std::string version;  // "v1.0-trainval", ...

  std::vector<Sensor> sensors;
  std::vector<CalibratedSensor> calibrated_sensors;
  std::vector<EgoPose> ego_poses;
  std::vector<Log> logs;
  std::vector<Scene> scenes;
  std::vector<Category> categories;
  std::vector<Instance> instances;
  std::vector<SampleRecord> samples;
  std::vector<SampleData> sample_data;  // kept records only, file order
  std::vector<Annotation> annotations;  // kept records only, file order
  std::string filename_pool;
  // Indices into `scenes` that LoadOptions selected, in file order.
  std::vector<Index> selected_scenes;

  std::string_view Filename(const SampleData& data) const {
    return std::string_view(filename_pool).substr(data.filename_offset, data.filename_size);
  }
  // Index into `sensors` of `channel`, or kNone.
  Index SensorByChannel(std::string_view channel) const;
  // The sample's keyframe sample_data of `channel`, or kNone.
  Index SampleDataOf(Index sample, std::string_view channel) const;
};

// Reads <dataroot>/<version>/*.json (13 tables). The three large tables
// (sample_data, sample_annotation, ego_pose) are streamed in bounded chunks on
// parallel threads. Throws InputError naming file, record (index and token)
// and field for a missing/unreadable file, a malformed or missing field, a
// duplicate token, or a token that names no record of its table.
Tables LoadTables(const std::filesystem::path& dataroot, const std::string& version,
                  const LoadOptions& options = {});

}  // namespace bev::dataset::nuscenes
