#pragma once

#include <optional>
#include <string>

namespace bev::fusemap {

// Where a dataset's world frame lies on the earth (views-and-layers.md,
// "Geodetic origins"). nuScenes map frames are metric east/north planes from
// the devkit's origin of each location: a transverse Mercator projection
// centred there, scale 1, false easting/northing 0, WGS84, so map x, y are
// its easting, northing. Argoverse 1.1 publishes no origin for its city
// frames: a local (engineering) metric CRS named after the city.
struct MapCrs {
  std::string name;   // "bevforge nuscenes boston-seaport map frame", ...
  std::string proj;   // the PROJ string (nuScenes), "" for a local CRS
  std::string wkt;    // what the GeoTIFF records
  bool geodetic = false;
  double origin_lat_deg = 0, origin_lon_deg = 0;  // geodetic only
};

// The devkit origin of a nuScenes location, or nullopt for a name it lacks.
struct LatLon {
  double lat_deg, lon_deg;
};
std::optional<LatLon> NuScenesOrigin(const std::string& location);

// Throws std::invalid_argument for a nuScenes location without an origin or
// an empty location.
MapCrs CrsFor(const std::string& dataset, const std::string& location);

}  // namespace bev::fusemap
