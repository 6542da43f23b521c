#pragma once

#include <cstdint>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace bev::fusemap {

// Where train and val overlap on the city, drawn from per-scene fused maps
// (`bevforge fuse` without --location: one map per scene, all of a location
// on one cell lattice). Per location: the cells observed by some train
// scene's map, by some val scene's map, and by both.
struct LocationOverlap {
  std::string location;
  std::size_t train_maps = 0, val_maps = 0;
  double train_m2 = 0, val_m2 = 0, both_m2 = 0;  // observed area (cells x cell area)
  std::vector<std::uint8_t> figure_png;
};

// Reads MAPDIR/fuse.json and the maps it lists; a map counts for train (val)
// when its scenes are all in `train` (`val`); others are ignored. Locations
// with no train or no val map are left out. Throws InputError naming the
// file on a fuse.json or map that cannot be read, or maps of one location
// at different resolutions.
std::vector<LocationOverlap> DrawSplitOverlap(const std::filesystem::path& map_dir,
                                              const std::set<std::string>& train,
                                              const std::set<std::string>& val);

}  // namespace bev::fusemap
