#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "fuse/log_odds.h"
#include "records/label_reader.h"

namespace bev::fusemap {

// One label to fuse, with what its shard sample says about where it lies.
struct LabelInput {
  std::string key;
  std::string group;        // scene (nuScenes) / log (Argoverse)
  std::string location;     // v2: the sample's location / city; v1: "" (not recorded)
  std::string sample_token;
  std::int64_t timestamp = 0;
  fuse::LabelFootprint footprint;       // label plane -> world (x, y)
  double ego_x_m = 0, ego_y_m = 0;      // world_from_ego's translation
  std::string source;                   // the tar it came from
  std::vector<std::uint8_t> label_bytes;  // the label file (PNG / .npy), still encoded
};

struct LabelSelection {
  std::string scene;                 // only this group, when set
  std::vector<std::string> scenes;   // only these groups, when non-empty
  std::string location;              // v2: only this location
};

// The labels of a bevforge output (labels.json v1 or v2) that `selection`
// picks, in time order (timestamp, then key). Poses come from each sample's
// <key>.json, so the output must have shards (--format shards or png,shards);
// a PNG-only output is an InputError naming labels.json. Throws InputError
// naming the tar, key and field on a <key>.json without the pose, grid or view
// the label needs, or one whose shape disagrees with labels.json.
std::vector<LabelInput> ReadLabelInputs(const std::filesystem::path& labels_dir,
                                        const records::LabelSetSpec& spec,
                                        const LabelSelection& selection);

}  // namespace bev::fusemap
