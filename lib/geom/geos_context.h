#pragma once

#include <geos_c.h>

namespace bev::geom {

// An owned context for the reentrant GEOS C API. GEOS contexts are not
// thread-safe; geometries are context-free, so one made in any thread's
// context may be read or freed in another. For modules that link GEOS.
class GeosContext {
 public:
  GeosContext();
  ~GeosContext();
  GeosContext(const GeosContext&) = delete;
  GeosContext& operator=(const GeosContext&) = delete;
  GEOSContextHandle_t get() const { return handle_; }

 private:
  GEOSContextHandle_t handle_;
};

// This thread's context: one per thread makes const queries reentrant.
GEOSContextHandle_t ThreadGeosContext();

}  // namespace bev::geom
