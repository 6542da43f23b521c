#include "geom/envelope_index.h"

#include <geos_c.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "geom/geos_context.h"
#include "geom/geos_geometry.h"

namespace bev::geom {
namespace {

bool Meets(const Envelope& b, const Envelope& w) {
  return b.x_max >= w.x_min && b.x_min <= w.x_max && b.y_max >= w.y_min && b.y_min <= w.y_max;
}

bool Finite(const Envelope& b) {
  return std::isfinite(b.x_min) && std::isfinite(b.y_min) && std::isfinite(b.x_max) &&
         std::isfinite(b.y_max);
}

}  // namespace

struct EnvelopeIndex::Impl {
  GEOSSTRtree* tree = nullptr;
  // The inserted geometries (the tree is queried by their envelopes).
  std::vector<GEOSGeometry*> geometries;
};

EnvelopeIndex::EnvelopeIndex(std::span<const Envelope> boxes)
    : boxes_(boxes.begin(), boxes.end()), impl_(std::make_unique<Impl>()) {
  GEOSContextHandle_t ctx = ThreadGeosContext();
  impl_->tree = GEOSSTRtree_create_r(ctx, 10);
  for (int id = 0; id < size(); ++id) {
    const Envelope& b = boxes_[id];
    // GEOS would take an inverted box as its hull, and a non-finite bound
    // upsets the tree's ordering: such boxes are tested plainly.
    if (!Finite(b) || !(b.x_min <= b.x_max && b.y_min <= b.y_max)) {
      untreed_.push_back(id);
      continue;
    }
    // A point, segment or rectangle: its envelope is the box.
    GEOSGeometry* g = GEOSGeom_createRectangle_r(ctx, b.x_min, b.y_min, b.x_max, b.y_max);
    if (g == nullptr) {
      untreed_.push_back(id);
      continue;
    }
    impl_->geometries.push_back(g);
    GEOSSTRtree_insert_r(ctx, impl_->tree, g, StrTreeItem(id));
  }
  // GEOS builds the tree on its first query: here, single-threaded, so that
  // later concurrent queries only read.
  GEOSGeometry* probe = GEOSGeom_createRectangle_r(ctx, 0, 0, 1, 1);
  std::vector<int> ignored;
  GEOSSTRtree_query_r(ctx, impl_->tree, probe, CollectStrTreeId, &ignored);
  GEOSGeom_destroy_r(ctx, probe);
}

EnvelopeIndex::~EnvelopeIndex() {
  // A context of its own: an index with static storage may outlive the
  // destroying thread's thread_local context.
  GeosContext context;
  GEOSSTRtree_destroy_r(context.get(), impl_->tree);
  for (GEOSGeometry* g : impl_->geometries) GEOSGeom_destroy_r(context.get(), g);
}

std::vector<int> EnvelopeIndex::Query(const Envelope& window) const {
  std::vector<int> ids;
  GEOSContextHandle_t ctx = ThreadGeosContext();
  GEOSGeometry* probe =
      Finite(window) && window.x_min <= window.x_max && window.y_min <= window.y_max
          ? GEOSGeom_createRectangle_r(ctx, window.x_min, window.y_min, window.x_max, window.y_max)
          : nullptr;
  if (probe == nullptr) {
    // No rectangle to probe the tree with: the plain test, box by box.
    for (int id = 0; id < size(); ++id)
      if (Meets(boxes_[id], window)) ids.push_back(id);
    return ids;
  }
  GEOSSTRtree_query_r(ctx, impl_->tree, probe, CollectStrTreeId, &ids);
  GEOSGeom_destroy_r(ctx, probe);
  for (const int id : untreed_)
    if (Meets(boxes_[id], window)) ids.push_back(id);
  // The tree's traversal order is not the input order; callers draw in input order.
  std::sort(ids.begin(), ids.end());
  return ids;
}

}  // namespace bev::geom
