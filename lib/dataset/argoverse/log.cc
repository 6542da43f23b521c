#include "dataset/argoverse/log.h"

#include <algorithm>
#include <charconv>

#include "core/input_error.h"
#include "dataset/argoverse/log_files.h"
#include "dataset/argoverse/npy.h"
#include "dataset/argoverse/ply.h"
#include "scene/validate.h"

namespace bev::dataset::argoverse {
namespace {

namespace fs = std::filesystem;

// Timestamps of files named <prefix><digits><suffix> in `dir`, sorted. Other
// names are not ours (editor backups, .DS_Store) and are skipped.
std::vector<std::int64_t> ListTimestamps(const fs::path& dir, std::string_view prefix,
                                         std::string_view suffix) {
  std::vector<std::int64_t> timestamps;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return timestamps;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.size() <= prefix.size() + suffix.size() || name.rfind(prefix, 0) != 0 ||
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    const std::string_view digits(name.data() + prefix.size(),
                                  name.size() - prefix.size() - suffix.size());
    std::int64_t ts = 0;
    const auto [ptr, err] = std::from_chars(digits.data(), digits.data() + digits.size(), ts);
    if (err != std::errc() || ptr != digits.data() + digits.size() || ts < 0)
      throw InputError(entry.path(), "file name", "timestamp",
                       "expected <digits> between '" + std::string(prefix) + "' and '" +
                           std::string(suffix) + "'");
    timestamps.push_back(ts);
  }
  std::sort(timestamps.begin(), timestamps.end());
  return timestamps;
}

std::string ImageName(std::string_view camera, std::int64_t timestamp_ns) {
  return std::string(camera) + "_" + std::to_string(timestamp_ns) + ".jpg";
}

}  // namespace

Log OpenLog(const fs::path& root, const std::string& split, const std::string& log_id) {
  Log log;
  log.root = root;
  log.split = split;
  log.log_id = log_id;
  const fs::path dir = log.dir();
  if (!fs::is_directory(dir)) throw InputError(dir, "log folder does not exist");
  log.calibration = ReadVehicleCalibration(dir / "vehicle_calibration_info.json");
  log.city = ReadCityName(dir / "city_info.json");
  log.lidar_timestamps_ns = ListTimestamps(dir / "lidar", "PC_", ".ply");
  for (const CameraCalibration& camera : log.calibration.cameras) {
    std::vector<std::int64_t> stamps = ListTimestamps(dir / camera.name, camera.name + "_", ".jpg");
    if (!stamps.empty()) log.camera_timestamps_ns.emplace(camera.name, std::move(stamps));
  }
  return log;
}

std::vector<std::string> ListLogIds(const fs::path& root, const std::string& split) {
  std::vector<std::string> ids;
  std::error_code ec;
  if (!fs::is_directory(root / split, ec)) return ids;
  for (const fs::directory_entry& entry : fs::directory_iterator(root / split))
    if (entry.is_directory() && fs::exists(entry.path() / "vehicle_calibration_info.json"))
      ids.push_back(entry.path().filename().string());
  std::sort(ids.begin(), ids.end());
  return ids;
}

std::optional<std::int64_t> NearestTimestamp(std::span<const std::int64_t> sorted_ns,
                                             std::int64_t target_ns, std::int64_t max_offset_ns) {
  if (sorted_ns.empty()) return std::nullopt;
  const auto after = std::lower_bound(sorted_ns.begin(), sorted_ns.end(), target_ns);
  std::int64_t best = 0;
  if (after == sorted_ns.end()) {
    best = sorted_ns.back();
  } else if (after == sorted_ns.begin()) {
    best = *after;
  } else {
    const std::int64_t before = *(after - 1);
    // <= keeps the earlier one on a tie, as numpy's argmin does.
    best = (target_ns - before <= *after - target_ns) ? before : *after;
  }
  const std::int64_t offset = best > target_ns ? best - target_ns : target_ns - best;
  if (offset > max_offset_ns) return std::nullopt;
  return best;
}

CityMaps::CityMaps(fs::path map_dir) : map_dir_(std::move(map_dir)) {}

std::shared_ptr<const scene::RasterMap> CityMaps::DrivableArea(const std::string& city) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (const auto it = loaded_.find(city); it != loaded_.end()) return it->second;
  // <CITY>_<id>_driveable_area_mat_<date>.npy; the id and date are not ours to
  // hard-code (both cities have one raster).
  const std::string prefix = city + "_";
  constexpr std::string_view kMarker = "_driveable_area_mat_";
  std::vector<fs::path> candidates;
  std::error_code ec;
  if (fs::is_directory(map_dir_, ec))
    for (const fs::directory_entry& entry : fs::directory_iterator(map_dir_)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind(prefix, 0) == 0 && name.find(kMarker) != std::string::npos &&
          entry.path().extension() == ".npy")
        candidates.push_back(entry.path());
    }
  if (candidates.size() != 1)
    throw InputError(map_dir_, city, "driveable_area_mat",
                     candidates.empty() ? "no drivable-area raster for this city"
                                        : "several drivable-area rasters for this city");
  const fs::path raster_path = candidates[0];
  std::string se2_name = raster_path.filename().string();
  se2_name.replace(se2_name.find(kMarker), kMarker.size(), "_npyimage_to_city_se2_");
  const NpyArray raster = NpyArray::Read(raster_path);
  const Eigen::Matrix3d pixel_from_city = ReadSe2Matrix(map_dir_ / se2_name);
  auto map = std::make_shared<const scene::RasterMap>(MakeDrivableRaster(raster, pixel_from_city));
  loaded_.emplace(city, map);
  return map;
}

scene::RasterMap MakeDrivableRaster(const NpyArray& raster, const Eigen::Matrix3d& pixel_from_city) {
  if (raster.shape().size() != 2)
    throw InputError(raster.source(), "header", "shape", "expected a 2-D raster");
  if (!((raster.dtype().kind == 'u' || raster.dtype().kind == 'b') && raster.dtype().item_size == 1))
    throw InputError(raster.source(), "header", "descr",
                     "expected uint8 or bool, got '" + raster.dtype().descr + "'");
  // Each side fits an int and the grid the resampler indexes (the real city
  // rasters are a few thousand pixels a side); 0 has no pixel to sample.
  constexpr std::int64_t kMaxRasterSide = 1 << 20;
  for (std::size_t axis = 0; axis < 2; ++axis)
    if (raster.shape()[axis] < 1 || raster.shape()[axis] > kMaxRasterSide)
      throw InputError(raster.source(), "header", "shape",
                       "raster side " + std::to_string(raster.shape()[axis]) +
                           " is outside 1.." + std::to_string(kMaxRasterSide));
  scene::RasterMap map;
  map.layer = "drivable_area";
  map.rows = static_cast<int>(raster.shape()[0]);
  map.cols = static_cast<int>(raster.shape()[1]);
  map.pixel_from_world = pixel_from_city;
  const std::span<const std::uint8_t> data = raster.data();
  if (!raster.fortran_order()) {
    map.values.assign(data.begin(), data.end());
  } else {
    map.values.resize(data.size());
    for (int r = 0; r < map.rows; ++r)
      for (int c = 0; c < map.cols; ++c)
        map.values[static_cast<std::size_t>(r) * map.cols + c] =
            data[static_cast<std::size_t>(c) * map.rows + r];
  }
  return map;
}

scene::Sample BuildSample(const Log& log, std::int64_t lidar_timestamp_ns,
                          const SampleOptions& options, CityMaps* maps, SampleStats* stats) {
  const fs::path dir = log.dir();
  const std::string ts = std::to_string(lidar_timestamp_ns);
  scene::Sample sample;
  sample.dataset = "argoverse";
  sample.group = log.log_id;
  sample.token = log.log_id + "_" + ts;
  sample.location = log.city;

  const geom::Rigid3 city_from_ego =
      ReadCityFromEgo(dir / "poses" / ("city_SE3_egovehicle_" + ts + ".json"));
  const fs::path calibration_file = dir / "vehicle_calibration_info.json";
  for (const std::string& name : options.cameras) {
    const CameraCalibration* calibration = log.calibration.Find(name);
    if (calibration == nullptr)
      throw InputError(calibration_file, "image_raw_" + name, "camera_data_", "camera missing");
    std::optional<std::int64_t> image_ns;
    if (const auto it = log.camera_timestamps_ns.find(name); it != log.camera_timestamps_ns.end())
      image_ns = NearestTimestamp(it->second, lidar_timestamp_ns, options.max_camera_offset_ns);
    if (!image_ns) {
      if (stats != nullptr) ++stats->cameras_skipped;
      continue;
    }
    if (stats != nullptr) ++stats->cameras_used;
    const bool stereo = name.rfind("stereo_", 0) == 0;
    scene::Camera camera;
    camera.channel = name;
    camera.key = log.log_id + "_" + name + "_" + std::to_string(*image_ns);
    camera.image_path =
        (fs::path(log.split) / log.log_id / name / ImageName(name, *image_ns)).generic_string();
    camera.timestamp = *image_ns;
    camera.width_px = stereo ? kStereoImageWidthPx : kRingImageWidthPx;
    camera.height_px = stereo ? kStereoImageHeightPx : kRingImageHeightPx;
    camera.intrinsics = calibration->Intrinsics();
    camera.ego_from_camera = calibration->ego_from_camera;
    // The reference pairs the image with the pose at the LiDAR time, not the image time.
    camera.world_from_camera = city_from_ego * calibration->ego_from_camera;
    sample.cameras.push_back(std::move(camera));
  }

  const std::vector<TrackedObject> objects = ReadTrackedObjects(
      dir / "per_sweep_annotations_amodal" / ("tracked_object_labels_" + ts + ".json"));
  sample.boxes.reserve(objects.size());
  for (const TrackedObject& object : objects) {
    scene::Box box;
    box.center_world = city_from_ego * object.center_ego;
    box.world_from_box_rotation = city_from_ego.linear() * object.ego_from_object.toRotationMatrix();
    box.length_m = object.length_m;
    box.width_m = object.width_m;
    box.height_m = object.height_m;
    box.category = object.label_class;
    box.class_index = ArgoverseClassIndex(object.label_class);
    sample.boxes.push_back(std::move(box));
  }

  const fs::path ply_path = dir / "lidar" / ("PC_" + ts + ".ply");
  LidarSweep lidar = ReadPly(ply_path, PlyColumns::kPointsOnly);
  scene::RequireSweepPoints(lidar.points.size(), ply_path);
  sample.sweep.points = std::move(lidar.points);
  sample.sweep.world_from_points = city_from_ego;
  sample.sweep.origin_in_points = log.calibration.ego_from_up_lidar.translation();
  sample.sweep.timestamp = lidar_timestamp_ns;
  sample.timestamp = lidar_timestamp_ns;
  sample.world_from_ego = city_from_ego;
  sample.ego_from_lidar = log.calibration.ego_from_up_lidar;
  sample.world_from_ego_wxyz = geom::QuaternionWxyz(city_from_ego.linear());
  sample.ego_from_lidar_wxyz = geom::QuaternionWxyz(sample.ego_from_lidar.linear());

  if (maps != nullptr) sample.raster_map = maps->DrivableArea(log.city);
  return sample;
}

}  // namespace bev::dataset::argoverse
