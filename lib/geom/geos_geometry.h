#pragma once

#include <geos_c.h>

#include "geom/polygon.h"

namespace bev::geom {

// Conversions between Polygon2 and GEOS geometries, for geom's GEOS users.
// A GEOS polygon of `polygon` (rings closed for GEOS); nullptr when GEOS
// refuses a ring (fewer than 3 vertices). The caller owns the result.
GEOSGeometry* MakeGeosPolygon(GEOSContextHandle_t ctx, const Polygon2& polygon);
// A GEOS ring's vertices without the closing repeat.
Ring ReadGeosRing(GEOSContextHandle_t ctx, const GEOSGeometry* ring);
// The polygonal parts of `g` (Polygon, MultiPolygon, collections), appended.
void CollectGeosPolygons(GEOSContextHandle_t ctx, const GEOSGeometry* g, std::vector<Polygon2>* out);

}  // namespace bev::geom
