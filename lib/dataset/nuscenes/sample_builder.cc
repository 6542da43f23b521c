#include "dataset/nuscenes/sample_builder.h"

#include <algorithm>
#include <stdexcept>

#include "core/check.h"
#include "core/files.h"
#include "core/input_error.h"
#include "dataset/nuscenes/lidar.h"
#include "dataset/nuscenes/map_expansion.h"
#include "geom/pose.h"
#include "scene/validate.h"

namespace bev::dataset::nuscenes {
namespace {

geom::Rigid3 ToRigid3(const std::array<double, 4>& wxyz, const std::array<double, 3>& t) {
  return geom::MakeRigid3(wxyz, Eigen::Vector3d(t[0], t[1], t[2]));
}

geom::Rigid3 GlobalFromEgo(const Tables& tables, const SampleData& data) {
  const EgoPose& pose = tables.ego_poses[data.ego_pose];
  return ToRigid3(pose.rotation_wxyz, pose.translation);
}

geom::Rigid3 EgoFromSensor(const Tables& tables, const SampleData& data) {
  const CalibratedSensor& cs = tables.calibrated_sensors[data.calibrated_sensor];
  return ToRigid3(cs.rotation_wxyz, cs.translation);
}

std::filesystem::path TablePath(const Tables& tables, const char* table) {
  return tables.dataroot / tables.version / (std::string(table) + ".json");
}

// The file a sample_data record names, refused unless it resolves inside the
// dataroot (after '..' and symlinks): a table must not make us read, or embed
// in a shard, /etc/passwd. `lexical_only` for camera images, which only
// --embed-images and view read, and check again (with the symlinks) there.
std::filesystem::path DataFile(const Tables& tables, const SampleData& data,
                               bool lexical_only = false) {
  const std::string_view name = tables.Filename(data);
  if (lexical_only ? !LexicallyInside(name) : !ResolvesInside(tables.dataroot, name))
    throw InputError(TablePath(tables, "sample_data"), "(token " + data.token.Hex() + ")",
                     "filename", "\"" + std::string(name) + "\" resolves outside the dataroot");
  return tables.dataroot / name;
}

scene::Sweep MakeSweep(const Tables& tables, const SampleData& data, bool load_points) {
  scene::Sweep sweep;
  sweep.world_from_points = GlobalFromEgo(tables, data) * EgoFromSensor(tables, data);
  sweep.timestamp = data.timestamp_us;
  if (load_points) {
    const std::filesystem::path file = DataFile(tables, data);
    sweep.points = ReadPcdBinPoints(file);
    scene::RequireSweepPoints(sweep.points.size(), file);
  }
  return sweep;
}

}  // namespace

scene::Sample BuildSample(const Tables& tables, Index sample_index, const SampleOptions& options) {
  BEV_CHECK(sample_index < tables.samples.size());
  const SampleRecord& record = tables.samples[sample_index];
  // Samples outside LoadOptions::scene_names have no built indices.
  BEV_CHECK(!record.data_by_sensor.empty());
  for (const std::string& camera : options.cameras) {
    const auto& all = AllCameraChannels();
    if (std::find(all.begin(), all.end(), camera) == all.end())
      throw std::invalid_argument("unknown nuScenes camera " + camera);
  }

  const Scene& scene_record = tables.scenes[record.scene];
  scene::Sample sample;
  sample.dataset = "nuscenes";
  sample.group = scene_record.name;
  sample.token = record.token.Hex();
  sample.location = tables.logs[scene_record.log].location;

  const std::string sample_name =
      std::to_string(sample_index) + " (token " + sample.token + ")";
  for (const std::string& channel : AllCameraChannels()) {
    if (std::find(options.cameras.begin(), options.cameras.end(), channel) == options.cameras.end())
      continue;
    const Index data_index = tables.SampleDataOf(sample_index, channel);
    if (data_index == kNone)
      throw InputError(TablePath(tables, "sample_data"), "", "sample_token",
                       "sample " + sample_name + " has no key frame of " + channel);
    const SampleData& data = tables.sample_data[data_index];
    const CalibratedSensor& cs = tables.calibrated_sensors[data.calibrated_sensor];
    if (!cs.has_intrinsics)
      throw InputError(TablePath(tables, "calibrated_sensor"), "(token " + cs.token.Hex() + ")",
                       "camera_intrinsic", "empty for camera " + channel);
    scene::Camera camera;
    camera.channel = channel;
    camera.key = data.token.Hex();
    DataFile(tables, data, /*lexical_only=*/true);  // before anything reads it
    camera.image_path = std::string(tables.Filename(data));
    camera.timestamp = data.timestamp_us;
    camera.width_px = data.width_px;
    camera.height_px = data.height_px;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) camera.intrinsics(r, c) = cs.intrinsics_rowmajor[3 * r + c];
    camera.ego_from_camera = EgoFromSensor(tables, data);
    camera.world_from_camera = GlobalFromEgo(tables, data) * camera.ego_from_camera;
    sample.cameras.push_back(std::move(camera));
  }

  for (const Index ann_index : record.annotations) {
    const Annotation& ann = tables.annotations[ann_index];
    const Category& category = tables.categories[ann.category];
    scene::Box box;
    box.center_world = Eigen::Vector3d(ann.translation[0], ann.translation[1], ann.translation[2]);
    box.world_from_box_rotation =
        geom::MakeRigid3(ann.rotation_wxyz, Eigen::Vector3d::Zero()).linear();
    box.width_m = ann.size_wlh[0];
    box.length_m = ann.size_wlh[1];
    box.height_m = ann.size_wlh[2];
    box.category = category.name;
    box.class_index = category.class_index;
    box.num_lidar_points = ann.num_lidar_pts;
    box.visibility_bin = ann.visibility_bin;
    sample.boxes.push_back(std::move(box));
  }

  const Index lidar_index = tables.SampleDataOf(sample_index, "LIDAR_TOP");
  if (lidar_index == kNone)
    throw InputError(TablePath(tables, "sample_data"), "", "sample_token",
                     "sample " + sample_name + " has no key frame of LIDAR_TOP");
  const SampleData& lidar = tables.sample_data[lidar_index];
  sample.sweep = MakeSweep(tables, lidar, options.load_points);
  sample.timestamp = lidar.timestamp_us;
  sample.world_from_ego = GlobalFromEgo(tables, lidar);
  sample.ego_from_lidar = EgoFromSensor(tables, lidar);
  sample.world_from_ego_wxyz = tables.ego_poses[lidar.ego_pose].rotation_wxyz;
  sample.ego_from_lidar_wxyz = tables.calibrated_sensors[lidar.calibrated_sensor].rotation_wxyz;

  Index previous = lidar.prev;
  for (int i = 0; i < options.lidar_sweeps && previous != kNone; ++i) {
    const SampleData& data = tables.sample_data[previous];
    if (options.load_points &&
        !std::filesystem::exists(DataFile(tables, data)))
      break;
    sample.previous_sweeps.push_back(MakeSweep(tables, data, options.load_points));
    previous = data.prev;
  }

  return sample;
}

MapPolygonsByLocation LoadMapsForLogs(const Tables& tables) {
  MapPolygonsByLocation maps;
  for (const Log& log : tables.logs) {
    if (maps.count(log.location) != 0) continue;
    maps[log.location] = std::make_shared<const std::vector<scene::MapPolygon>>(
        LoadMapExpansion(MapExpansionPath(tables.dataroot, log.location)));
  }
  return maps;
}

}  // namespace bev::dataset::nuscenes
