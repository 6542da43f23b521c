#pragma once

#include <geos_c.h>

#include <cstdint>
#include <vector>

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

// Ids stored as GEOS STRtree items: id + 1, so that no item is a null pointer.
inline void* StrTreeItem(int id) { return reinterpret_cast<void*>(static_cast<std::intptr_t>(id) + 1); }
// A GEOSSTRtree_query_r callback appending each item's id to the
// std::vector<int> passed as userdata.
inline void CollectStrTreeId(void* item, void* userdata) {
  static_cast<std::vector<int>*>(userdata)->push_back(static_cast<int>(reinterpret_cast<std::intptr_t>(item) - 1));
}

}  // namespace bev::geom
