#include "gdalio/gdal_io.h"

#include "core/loadable_module.h"

namespace bev::gdalio {
namespace {

GdalApi& Load() {
  const LoadableModule module{
      .what = "GDAL",
      .file_name = kModuleFileName,
      .env_var = kModuleEnvVar,
      .build_path = BEV_GDAL_MODULE_BUILD_PATH,
      .target = "bevforge_gdal",
      .needed_for = "reading and writing fused maps (fuse, view of a .tif, splits check --maps)",
      .entry_symbol = kEntrySymbol,
  };
  return LoadModuleOrThrow<GdalApi, GdalModuleError>(module, kInterfaceVersion);
}

}  // namespace

GdalApi& LoadGdal() {
  // A throwing initialiser leaves it unset: the next call tries again.
  static GdalApi& api = Load();
  return api;
}

}  // namespace bev::gdalio
