#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace bev::synth {

// A synthetic Argoverse 1.1 (3D tracking) dataset in the on-disk layout of
// formats.md, built on the shared synthetic world (world.h) and LiDAR ray
// caster (lidar_sim.h):
//   OUT/<split>/<log_id>/vehicle_calibration_info.json   7 ring + 2 stereo cameras, 2 lidars
//   OUT/<split>/<log_id>/city_info.json
//   OUT/<split>/<log_id>/poses/city_SE3_egovehicle_<ts>.json
//   OUT/<split>/<log_id>/lidar/PC_<ts>.ply               10 Hz, 64 beams, ego frame
//   OUT/<split>/<log_id>/per_sweep_annotations_amodal/tracked_object_labels_<ts>.json
//   OUT/<split>/<log_id>/<ring camera>/<ring camera>_<ts>.jpg   30 Hz, 1920x1200
//   OUT/map_files/<CITY>_<id>_{driveable_area_mat,npyimage_to_city_se2,ground_height_mat}_2019_05_28.npy
//   OUT/map_files/pruned_argoverse_<CITY>_<id>_vector_map.xml
//   OUT/map_files/<CITY>_<id>_halluc_bbox_table.npy (lane segment bounding boxes, N x 4 float64)
//   OUT/map_files/<CITY>_<id>_tableidx_to_laneid_map.json ({"row": lane_id}): with the above,
//   everything argoverse-api's ArgoverseMap() loads at construction
// Logs alternate between the cities MIA (10316) and PIT (10314) and are dealt
// round-robin to `splits`. Timestamps are integer nanoseconds. The egovehicle
// origin is on the rear axle, 0.33 m above the ground (ground z = 0 in the
// city frame). Deterministic: the same options give the same bytes.
struct ArgoverseSynthOptions {
  std::filesystem::path output_dir;
  int num_logs = 2;
  int frames_per_log = 10;  // LiDAR sweeps per log
  std::uint64_t seed = 0;
  std::vector<std::string> splits = {"train1", "val"};
  int lidar_rays = 107520;             // 64 beams x 1680 azimuth steps
  double annotation_range_m = 100.0;   // objects this close to the ego are labelled
  int jpeg_quality = 75;
  // Each log drops the image nearest one (sweep, camera) pair, so that camera
  // has no image within half a frame of that sweep (readers must skip it).
  bool drop_one_image_per_log = true;
};

struct ArgoverseSynthReport {
  int logs = 0;
  int sweeps = 0;
  int images = 0;
  int dropped_images = 0;  // (sweep, camera) pairs left without an image in time
  std::int64_t lidar_points = 0;
  std::int64_t annotations = 0;
  std::int64_t files = 0;
  std::int64_t bytes = 0;
  double seconds = 0.0;
};

// Writes the dataset under options.output_dir (created; files of the same
// names are replaced). Throws std::runtime_error on I/O failure.
ArgoverseSynthReport WriteArgoverseDataset(const ArgoverseSynthOptions& options);

}  // namespace bev::synth
