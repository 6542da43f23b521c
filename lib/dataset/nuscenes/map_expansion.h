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

// <dataroot>/maps/expansion/<location>.json.
std::filesystem::path MapExpansionPath(const std::filesystem::path& dataroot,
                                       const std::string& location);

}  // namespace bev::dataset::nuscenes
