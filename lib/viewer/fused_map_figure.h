#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "viewer/rgb_image.h"

namespace bev::viewer {

// A fused map (bevforge fuse) to draw: north up, row 0 north, one
// probability plane per layer and the observation count, row-major.
struct FusedMapPicture {
  int width = 0;
  int height = 0;
  double resolution_m = 0;
  std::vector<std::string> layer_names;
  std::vector<int> layer_bits;  // palette index of each layer (its bit in the labels)
  std::vector<const float*> probability;
  const float* count = nullptr;
  // The ego trajectory in map pixels (x = column, y = row, continuous).
  std::vector<std::pair<double, double>> trajectory_px;
  std::string title;
};

// The figure: the map (each observed cell coloured by the last layer in
// order whose probability is above 0.5, white when none, black where nothing
// observed it) scaled up to at least ~600 px, the trajectory in red with its
// start marked, a scale bar, and a legend in the label palette.
RgbImage RenderFusedMapFigure(const FusedMapPicture& picture);

// Where two splits' fused maps were observed: cells[i] bit 0 = some train
// map observed it, bit 1 = some val map did; north up, row 0 north.
struct OverlapPicture {
  int width = 0;
  int height = 0;
  double resolution_m = 0;
  std::vector<std::uint8_t> cells;
  std::string title;
};
// Train only blue, val only orange, both red, neither white; scale bar, legend.
RgbImage RenderOverlapFigure(const OverlapPicture& picture);

}  // namespace bev::viewer
