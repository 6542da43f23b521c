#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "dataset/nuscenes/tables.h"
#include "scene/sample.h"

namespace bev::dataset::nuscenes {

// The six cameras in the order the labels iterate them (label-semantics.md).
inline const std::vector<std::string>& AllCameraChannels() {
  static const std::vector<std::string> kChannels = {"CAM_FRONT",      "CAM_FRONT_LEFT",
                                                     "CAM_FRONT_RIGHT", "CAM_BACK_LEFT",
                                                     "CAM_BACK_RIGHT",  "CAM_BACK"};
  return kChannels;
}

// Map polygons per location ("singapore-onenorth" -> polygons), shared by
// every sample of that location.
using MapPolygonsByLocation =
    std::map<std::string, std::shared_ptr<const std::vector<scene::MapPolygon>>>;

struct SampleOptions {
  // Which cameras to include; the output keeps AllCameraChannels() order
  // whatever the order here. A name that is not one of the six is rejected
  // (std::invalid_argument).
  std::vector<std::string> cameras = AllCameraChannels();
  // Read the LIDAR_TOP .pcd.bin files (needs the blobs under the dataroot).
  // false: poses and timestamps only (metadata).
  bool load_points = true;
  // Also attach up to this many previous LIDAR_TOP sample_data (the prev
  // chain, sweeps/ folder) as previous_sweeps, newest first. A sweep whose
  // file is absent ends the chain there (sweeps/ is optional).
  int lidar_sweeps = 0;
};

// Fills scene::Sample for keyframe `sample` (an index into tables.samples,
// which must belong to a selected scene):
// - cameras: key = camera sample_data token, image_path = its filename,
//   world_from_camera = global_from_ego(the camera's own ego pose) *
//   ego_from_camera;
// - boxes: the sample's annotations (global frame, size [w, l, h] -> width,
//   length, height), class_index from DetectionClassIndex;
// - sweep: the LIDAR_TOP keyframe in its sensor frame, world_from_points =
//   global_from_ego(the lidar's ego pose) * ego_from_lidar; the sample's
//   world_from_ego and ego_from_lidar are those two factors.
// Throws InputError when the sample lacks a keyframe of a requested camera or
// of LIDAR_TOP, a camera has no intrinsics, or a point file is bad.
scene::Sample BuildSample(const Tables& tables, Index sample, const SampleOptions& options);

// Loads <dataroot>/maps/expansion/<location>.json for every location in
// tables.logs (each once).
MapPolygonsByLocation LoadMapsForLogs(const Tables& tables);

}  // namespace bev::dataset::nuscenes
