#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "geom/polygon.h"
#include "geom/view.h"

namespace bev::records {

// One vector map element of a view (schemas/vectors.schema.json).
struct VectorElement {
  std::string class_name;        // the layer's name: divider, ped_crossing, boundary, ...
  int class_index = 0;           // its index in `classes` (the layer's bit)
  bool closed = false;           // a ring: the last point repeats the first
  std::vector<geom::Point2> points;  // [x, y] in the view's frame, metres
  std::vector<std::string> tokens;   // the map records it comes from
};

// What every sample's vectors file shares.
struct VectorsHeader {
  geom::ViewFrame frame = geom::ViewFrame::kEgo;
  double x_min_m = 0, x_max_m = 0, y_min_m = 0, y_max_m = 0;  // the view's extent
  std::vector<std::string> classes;  // the layer names, in bit order
  int points_per_element = 0;        // 0: as clipped
};

// <key>.vectors.json (bevforge-vectors-v1): the header and the elements in
// the given order. Coordinates are rounded to 1 µm, so the text is the same
// on any machine that computes the same doubles and stays small.
std::string MapVectorsJson(const std::string& key, const VectorsHeader& header,
                           const std::vector<VectorElement>& elements);

// Where the vectors of the label at `label_path` go: <key>.vectors.json beside
// it (the label's extension replaced).
std::filesystem::path VectorsPathOf(const std::filesystem::path& label_path);

}  // namespace bev::records
