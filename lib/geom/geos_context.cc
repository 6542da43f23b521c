#include "geom/geos_context.h"

#include "core/check.h"

namespace bev::geom {

GeosContext::GeosContext() : handle_(GEOS_init_r()) { BEV_CHECK(handle_ != nullptr); }

GeosContext::~GeosContext() { GEOS_finish_r(handle_); }

GEOSContextHandle_t ThreadGeosContext() {
  thread_local GeosContext context;
  return context.get();
}

}  // namespace bev::geom
