#pragma once

#include <Eigen/Core>
#include <vector>

namespace bev::geom {

using Point2 = Eigen::Vector2d;
// A closed ring; the last vertex is NOT a repeat of the first.
using Ring = std::vector<Point2>;

// A planar polygon with holes, in whatever 2-D frame its owner states.
struct Polygon2 {
  Ring exterior;
  std::vector<Ring> holes;
};

}  // namespace bev::geom
