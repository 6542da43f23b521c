#pragma once

#include "core/grid.h"
#include "core/grid_spec.h"

namespace bev::visibility {

// Which point of a cell stands for it: its centre (bevforge default) or its
// lower corner (x_min + c*res, z_min + r*res), as the reference samples.
enum class CellPoint { kCenter, kCorner };

// 1 where the cell's point projects into the image horizontally:
// u = (x / z) * fu + cu lies in [0, width_px). Only the horizontal field of
// view is tested (a BEV cell has no height). Cells with z <= 0 are outside.
// fu, cu in pixels (intrinsics K(0,0), K(0,2)).
Mask FieldOfViewMask(const GridSpec& spec, double fu_px, double cu_px, int width_px,
                     CellPoint point);

}  // namespace bev::visibility
