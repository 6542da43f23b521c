#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dataset/argoverse/calibration.h"
#include "dataset/argoverse/npy.h"
#include "scene/sample.h"

namespace bev::dataset::argoverse {

// The 7 ring cameras, in the order the reference labels them.
inline constexpr std::array<std::string_view, 7> kRingCameras = {
    "ring_front_center", "ring_front_left", "ring_front_right", "ring_rear_left",
    "ring_rear_right",   "ring_side_left",  "ring_side_right"};
inline constexpr int kRingImageWidthPx = 1920;
inline constexpr int kRingImageHeightPx = 1200;
inline constexpr int kStereoImageWidthPx = 2464;
inline constexpr int kStereoImageHeightPx = 2056;

// Half a 30 Hz ring-camera period. Integer division: for integer offsets,
// |dt| <= 16'666'666 ns is exactly |dt| <= 1e9 / 60 ns.
inline constexpr std::int64_t kHalfRingCameraPeriodNs = 1'000'000'000 / 60;

// One log folder <root>/<split>/<log_id>/ and what is read once per log.
// Timestamps are integer nanoseconds parsed from file names, sorted ascending.
struct Log {
  std::filesystem::path root;
  std::string split;
  std::string log_id;
  std::string city;  // city_info.json
  VehicleCalibration calibration;
  std::vector<std::int64_t> lidar_timestamps_ns;  // lidar/PC_<ts>.ply
  // <camera>/<camera>_<ts>.jpg for each calibrated camera (ring and stereo)
  // with at least one image.
  std::map<std::string, std::vector<std::int64_t>, std::less<>> camera_timestamps_ns;

  std::filesystem::path dir() const { return root / split / log_id; }
};

// Reads calibration and city, lists the sweeps and camera images. Files in
// those folders with other names are ignored; a matching prefix with a bad
// timestamp is an InputError.
Log OpenLog(const std::filesystem::path& root, const std::string& split,
            const std::string& log_id);

// The log folders of <root>/<split>, sorted by name (empty if the split is absent).
std::vector<std::string> ListLogIds(const std::filesystem::path& root, const std::string& split);

// The element of `sorted_ns` nearest `target_ns` if |difference| <= max_offset_ns
// (inclusive), else nullopt. Ties go to the earlier timestamp (numpy argmin).
std::optional<std::int64_t> NearestTimestamp(std::span<const std::int64_t> sorted_ns,
                                             std::int64_t target_ns, std::int64_t max_offset_ns);

// Drivable-area rasters of <root>/map_files, loaded on first request per city
// and then shared by every sample of that city. Thread-safe.
class CityMaps {
 public:
  explicit CityMaps(std::filesystem::path map_dir);
  // <CITY>_<id>_driveable_area_mat_<date>.npy (uint8, 2-D) with its
  // <CITY>_<id>_npyimage_to_city_se2_<date>.npy as pixel_from_world.
  // Throws InputError naming the map folder when the city has no raster.
  std::shared_ptr<const scene::RasterMap> DrivableArea(const std::string& city);

 private:
  std::filesystem::path map_dir_;
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<const scene::RasterMap>, std::less<>> loaded_;
};

struct SampleOptions {
  // Nearest image per camera must lie within this of the LiDAR time.
  std::int64_t max_camera_offset_ns = kHalfRingCameraPeriodNs;
  // Cameras to include, in output order; default the 7 ring cameras.
  std::vector<std::string> cameras = {kRingCameras.begin(), kRingCameras.end()};
};

struct SampleStats {
  int cameras_used = 0;
  int cameras_skipped = 0;  // no image within max_camera_offset_ns
};

// The scene::Sample of one LiDAR sweep: cameras with an image in time (key
// "<log>_<camera>_<image ts>", world_from_camera = city_from_ego at the LiDAR
// time * ego_from_camera), boxes in the city frame, the sweep in the ego frame
// (world_from_points = city_from_ego, origin = up-LiDAR position), and the
// city's drivable raster when `maps` is given (nullptr: no raster).
// `stats` (optional) accumulates camera counts.
scene::Sample BuildSample(const Log& log, std::int64_t lidar_timestamp_ns,
                          const SampleOptions& options, CityMaps* maps, SampleStats* stats);

// Converts a drivable-area array + SE(2) matrix into a RasterMap (C order).
scene::RasterMap MakeDrivableRaster(const NpyArray& raster, const Eigen::Matrix3d& pixel_from_city);

}  // namespace bev::dataset::argoverse
