#pragma once

#include <cstdint>
#include <string>
#include <span>
#include <string_view>
#include <vector>

namespace bev {

// A scalar field of a map record (nuScenes: stop_line_type, lane_type,
// is_intersection), kept for the layer sets that filter on it.
struct RecordField {
  std::string name;
  std::string value;     // the string, or "true" / "false"
  bool boolean = false;  // the JSON value was a boolean
  friend bool operator==(const RecordField&, const RecordField&) = default;
};

// A condition on a map record: its field `name` holds one of `values`
// (strings and booleans, compared with their JSON type).
struct RecordFilter {
  std::string field;
  std::vector<RecordField> values;  // each value's name is `field`
};

// What feeds one output layer. A layer may list several sources (a union):
// `divider` = road_divider ∪ lane_divider, `vehicle` = every vehicle.* box.
struct LayerSources {
  // Map polygon layers by the map's own names (drivable_area, ped_crossing,
  // walkway, carpark_area, ...): scene::MapPolygon::layer.
  std::vector<std::string> map_polygons;
  // Box categories by the dataset's names (vehicle.car, VEHICLE, ...); an
  // entry ending in ".*" matches every category under that prefix
  // ("vehicle.*" matches vehicle.car and vehicle.bus.rigid), "*" matches all.
  std::vector<std::string> boxes;
  // Raster maps by layer name (scene::RasterMap::layer: drivable_area).
  std::vector<std::string> rasters;
  // Map line layers (road_divider, lane_divider), drawn line_width_m wide.
  std::vector<std::string> map_lines;
  // Map polygon layers whose UNION's boundary (exterior and hole rings) is
  // drawn as a line line_width_m wide: HDMapNet's road boundary
  // (road_segment + lane), a ped crossing's outline.
  std::vector<std::string> map_polygon_boundaries;
  double line_width_m = 1.0;
  // Conditions every map record of this layer's map sources (polygons, lines,
  // boundaries) must meet to be drawn, all of them (`where` in a layer set
  // file); a record without the field does not meet it. Empty: every record.
  std::vector<RecordFilter> where;

  // Whether a map record with these fields passes `where`.
  bool MatchesRecord(std::span<const RecordField> fields) const;

  bool empty() const {
    return map_polygons.empty() && boxes.empty() && rasters.empty() && map_lines.empty() &&
           map_polygon_boundaries.empty();
  }
  // Whether line_width_m applies: the layer draws lines or boundaries.
  bool draws_lines() const { return !map_lines.empty() || !map_polygon_boundaries.empty(); }
};

struct Layer {
  std::string name;
  LayerSources sources;
};

// The ordered layers of a label: bit k of a cell is layer k, the bit after the
// last layer is INVALID (views-and-layers.md). Layers are non-exclusive: a box
// whose category two layers name sets both bits.
struct LayerSet {
  // Up to 63 layers + INVALID fit a 64-bit cell.
  static constexpr int kMaxLayers = 63;

  std::string name;     // "nuscenes-pon", "nuscenes-lss", a user file's name
  std::string dataset;  // "nuscenes" | "argoverse" | "" (any)
  std::vector<Layer> layers;

  int num_layers() const { return static_cast<int>(layers.size()); }
  int invalid_bit() const { return num_layers(); }
  // Index of the layer called `name`, or -1.
  int IndexOf(std::string_view name) const;
  std::vector<std::string> LayerNames() const;
  // Bit mask of the layers whose box sources match `category`; 0 = unmapped.
  std::uint64_t BoxLayers(std::string_view category) const;
  // Bit mask of the layers fed by map polygon layer / raster `layer`.
  std::uint64_t MapPolygonLayers(std::string_view layer) const;
  std::uint64_t RasterLayers(std::string_view layer) const;
  std::uint64_t MapLineLayers(std::string_view layer) const;
  // Every map polygon / line layer name some layer uses, in first-use order
  // (polygon sources include the layers of map_polygon_boundaries: both need
  // the polygons read).
  std::vector<std::string> MapPolygonSources() const;
  std::vector<std::string> MapLineSources() const;
  // Every record field some layer's `where` names, in first-use order.
  std::vector<std::string> RecordFilterFields() const;
  // True when every cell value fits the paper's 16-bit PNG (<= 15 layers).
  bool FitsSixteenBits() const { return num_layers() + 1 <= 16; }
};

// Whether a box source entry matches a category (exact, "prefix.*" or "*").
bool CategoryMatches(std::string_view pattern, std::string_view category);

}  // namespace bev
