#pragma once

#include <vector>

#include "core/grid.h"
#include "core/grid_spec.h"
#include "geom/bev_frame.h"

namespace bev::visibility {

// Which point of a cell stands for it: its centre (bevforge default) or its
// lower corner (x_min + c*res, z_min + r*res), as the reference samples.
enum class CellPoint { kCenter, kCorner };

// Columns [begin, end) of one row of a grid; empty when begin >= end.
struct ColumnSpan {
  int begin = 0, end = 0;
};

// 1 where the cell's point projects into the image horizontally:
// u = (x / z) * fu + cu lies in [0, width_px). Only the horizontal field of
// view is tested (a BEV cell has no height). Cells with z <= 0 are outside.
// fu, cu in pixels (intrinsics K(0,0), K(0,2)).
Mask FieldOfViewMask(const GridSpec& spec, double fu_px, double cu_px, int width_px,
                     CellPoint point);

// Per row of `spec`, the columns holding FieldOfViewMask's 1s: exactly them
// (one run per row when fu > 0), else from the row's first to its last.
std::vector<ColumnSpan> FieldOfViewSpans(const GridSpec& spec, double fu_px, double cu_px, int width_px,
                                         CellPoint point);

// The same test for the cell centres of any grid whose plane maps into the
// camera's BEV plane (x, z) by `camera_from_grid`: sets the cells in view to 1
// and leaves the others. For ground views seen by several cameras (OR of the
// masks of every camera = inside some camera's horizontal field of view).
void MarkFieldOfView(const GridSpec& spec, const geom::Affine2& camera_from_grid, double fu_px,
                     double cu_px, int width_px, Mask* mask);

}  // namespace bev::visibility
