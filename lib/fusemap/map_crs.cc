#include "fusemap/map_crs.h"

#include <array>
#include <cstdio>
#include <stdexcept>

#include "gdalio/gdal_io.h"

namespace bev::fusemap {

namespace {

struct Origin {
  const char* location;
  LatLon origin;
};
// nuscenes-devkit's map origins (views-and-layers.md, "Geodetic origins").
constexpr std::array<Origin, 4> kNuScenesOrigins = {{
    {"boston-seaport", {42.336849169438615, -71.05785369873047}},
    {"singapore-onenorth", {1.2882100868743724, 103.78475189208984}},
    {"singapore-hollandvillage", {1.2993652317780957, 103.78217697143555}},
    {"singapore-queenstown", {1.2782562240223188, 103.76741409301758}},
}};

}  // namespace

std::optional<LatLon> NuScenesOrigin(const std::string& location) {
  for (const Origin& o : kNuScenesOrigins)
    if (location == o.location) return o.origin;
  return std::nullopt;
}

MapCrs CrsFor(const std::string& dataset, const std::string& location) {
  if (location.empty()) throw std::invalid_argument("no location to place the map on the earth");
  MapCrs crs;
  if (dataset == "nuscenes") {
    const std::optional<LatLon> origin = NuScenesOrigin(location);
    if (!origin)
      throw std::invalid_argument("nuScenes location '" + location +
                                  "' has no devkit origin (boston-seaport, singapore-onenorth, "
                                  "singapore-hollandvillage, singapore-queenstown)");
    char proj[256];
    std::snprintf(proj, sizeof proj,
                  "+proj=tmerc +lat_0=%.17g +lon_0=%.17g +k=1 +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs",
                  origin->lat_deg, origin->lon_deg);
    crs.proj = proj;
    crs.geodetic = true;
    crs.origin_lat_deg = origin->lat_deg;
    crs.origin_lon_deg = origin->lon_deg;
    crs.name = "bevforge nuscenes " + location + " map frame";
    crs.wkt = gdalio::LoadGdal().ProjectedCrsWkt(crs.proj, crs.name);
  } else {
    crs.name = "bevforge " + dataset + " " + location + " city frame";
    crs.wkt = gdalio::LoadGdal().LocalMetricCrsWkt(crs.name);
  }
  return crs;
}

}  // namespace bev::fusemap
