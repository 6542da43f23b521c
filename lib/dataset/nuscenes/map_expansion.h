#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "scene/sample.h"

namespace bev::dataset::nuscenes {

// The polygon layers of a nuScenes map expansion file
// (maps/expansion/<location>.json, versions 1.0 .. 1.3; 1.0 may lack the
// "version" key; unlike the devkit, which refuses < 1.3, every version is
// read). Layers (MapPolygon::layer, the file's layer names):
//   drivable_area (every polygon of polygon_tokens), ped_crossing,
//   walkway, carpark_area (polygon_token).
// Order: layer by layer as above, records in file order, a drivable_area
// record's polygons in list order. Coordinates are the global frame, metres;
// rings are not closed (last vertex != first). `valid` is GEOS isValid of
// exterior + holes; invalid polygons are returned too, flagged.
// Throws InputError (file, record, field) when the file is not JSON, a layer
// or field is missing or mistyped, or a token names no node/polygon.
std::vector<scene::MapPolygon> LoadMapExpansion(const std::filesystem::path& path);

// Which layers beyond the paper's four polygon layers to read.
struct MapLayerRequest {
  // Any of road_segment, road_block, lane, stop_line (polygon_token records).
  std::vector<std::string> polygon_layers;
  // Any of road_divider, lane_divider (line_token records -> the line
  // layer's node_tokens; lines with no node are skipped). traffic_light lines
  // are not read.
  std::vector<std::string> line_layers;
  // Record fields to keep on every polygon and line read (MapPolygon::fields,
  // MapLine::fields): string and boolean values only; a field that is absent
  // or of another type is not kept (so no filter matches it).
  std::vector<std::string> record_fields;
};
struct MapLayers {
  std::vector<scene::MapPolygon> polygons;  // the four, then the requested ones
  std::vector<scene::MapLine> lines;        // layer by layer, records in file order
};
// The same file with the requested extra layers. The extra layers are
// optional (a map without them gives none; synthetic and early maps may lack
// them); names outside the lists above are ignored here (the layer set's
// reader reports them).
MapLayers LoadMapLayers(const std::filesystem::path& path, const MapLayerRequest& request);

// <dataroot>/maps/expansion/<location>.json.
std::filesystem::path MapExpansionPath(const std::filesystem::path& dataroot,
                                       const std::string& location);

}  // namespace bev::dataset::nuscenes
