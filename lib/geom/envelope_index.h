#pragma once

#include <memory>
#include <span>
#include <vector>

namespace bev::geom {

// A closed axis-aligned box, world (x, y) metres.
struct Envelope {
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;
};

// A spatial index over boxes (the envelopes of a location's map lines), built
// once: the same kind of tree as PolygonIndex (GEOS STRtree, node capacity 10,
// insertion in input order). A box whose bounds are not all finite stays out
// of the tree and is tested on every query, so the answer is always that of
// the plain test below, box by box.
//
// Thread-safety: as PolygonIndex (built in the constructor; each thread
// queries with its own GEOS context).
class EnvelopeIndex {
 public:
  explicit EnvelopeIndex(std::span<const Envelope> boxes);
  ~EnvelopeIndex();
  EnvelopeIndex(const EnvelopeIndex&) = delete;
  EnvelopeIndex& operator=(const EnvelopeIndex&) = delete;

  int size() const { return static_cast<int>(boxes_.size()); }

  // The ids (input positions) of the boxes b with b.x_max >= x_min,
  // b.x_min <= x_max, b.y_max >= y_min and b.y_min <= y_max (touching
  // counts), ascending.
  std::vector<int> Query(const Envelope& window) const;

 private:
  struct Impl;
  std::vector<Envelope> boxes_;
  std::vector<int> untreed_;  // ids of boxes with a non-finite bound
  std::unique_ptr<Impl> impl_;
};

}  // namespace bev::geom
