#pragma once

#include <vector>

#include "core/grid.h"
#include "geom/polygon.h"

namespace bev::raster {

// nuscenes-devkit's pixel rules for map masks (NuScenesMapExplorer
// mask_for_polygons / mask_for_lines, as BEVFusion's map targets use them),
// drawn by the same OpenCV calls. Coordinates are canvas pixels: x = column,
// y = row of `mask`; a pixel (row, col) stands for the point (col, row), its
// lower corner, not its centre.

// The polygons of one map geometry: every ring's coordinates rounded half to
// even (numpy's round), then cv::fillPoly of all exteriors with 1 followed by
// cv::fillPoly of all holes with 0 (8-connected edges). Rings are passed as
// GEOS gives them, closing vertex included. A hole clears whatever is under
// it, an earlier polygon's cells included: the devkit does the same.
void FillPolygonsDevkit(const std::vector<geom::Ring>& exteriors, const std::vector<geom::Ring>& holes,
                        Mask* mask);

// One open polyline: its coordinates truncated toward zero (numpy's int32
// cast, not rounding), then cv::polylines with thickness 2, 8-connected.
void DrawPolylineDevkit(const std::vector<geom::Point2>& points, Mask* mask);

}  // namespace bev::raster
