#pragma once

#include <string>
#include <vector>

#include "core/layer_set.h"
#include "geom/polyline.h"
#include "geom/view.h"
#include "labels/label_view.h"

namespace bev::labels {

// One map element as a polyline: a divider, or one ring (or a cut-open piece
// of a ring) of the outline of a layer's polygons.
struct MapElement {
  int layer = 0;          // index into the layer set
  geom::Polyline2 line;   // coordinates: see the function that made it
  std::vector<std::string> tokens;  // the map records it comes from, sorted, unique
};

// Which sources of a layer make elements.
struct ElementSources {
  bool lines = true;        // map_lines
  bool boundaries = true;   // map_polygon_boundaries
  bool polygons = false;    // map_polygons, outlined like boundaries
};

// The map elements of one layer's `sources` that lie in `window`, a
// rectangle of the view's plane (GridSpec x = columns, z = rows), in plane
// coordinates, each tagged with `layer`:
//  - lines: each line of those layers clipped to the window (one element per
//    stay inside);
//  - boundaries (and polygons): the outline of the union of those layers'
//    polygons, each ring clipped to the window (closed when entirely inside
//    it). The polygons are clipped to the window grown by a metre before the
//    union, so the cut edges they gain lie outside the window and never
//    become outline.
// Order: lines before outlines, the sources as listed, lines in map order,
// outlines in GEOS's union order. Elements of zero length are dropped.
std::vector<MapElement> LayerElementsInWindow(const MapIndex& map, const LayerSources& sources, int layer,
                                              const geom::View& view, const geom::Rect& window,
                                              const ElementSources& which);

struct VectorOptions {
  int points_per_element = 0;  // >= 2: resample each element to this many points; 0 = as clipped
};

// The vector ground truth of a view (`--vectors`): every layer with map
// sources (lines, boundaries, polygons), its elements clipped to the view's
// extent, in layer order. Points are [x, y] of the view's frame in metres,
// the label's index axes: ego/lidar x, y; camera view depth z, camera x.
// A closed element's last point repeats its first (as MapTR and shapely
// write a ring), resampled or not; resampled elements have exactly
// points_per_element points, equally spaced along the element.
std::vector<MapElement> MapVectorsInView(const MapIndex& map, const LayerSet& layers,
                                         const geom::View& view, const VectorOptions& options);

}  // namespace bev::labels
