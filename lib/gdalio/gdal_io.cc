#include "gdalio/gdal_io.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace bev::gdalio {
namespace {

namespace fs = std::filesystem;

using EntryPoint = GdalApi* (*)(int);

// Where to look, in order. A set $BEV_GDAL_MODULE is the only candidate (a
// wrong override must not be hidden by a module found elsewhere).
std::vector<fs::path> Candidates(bool* from_environment) {
  const char* override_path = std::getenv(kModuleEnvVar);
  *from_environment = override_path && *override_path;
  if (*from_environment) return {fs::path(override_path)};
  std::vector<fs::path> paths;
  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  if (!error) paths.push_back(exe.parent_path() / kModuleFileName);
  const fs::path built = BEV_GDAL_MODULE_BUILD_PATH;
  if (paths.empty() || fs::weakly_canonical(paths[0], error) != fs::weakly_canonical(built, error))
    paths.push_back(built);
  return paths;
}

GdalApi& Load() {
  bool from_environment = false;
  const std::vector<fs::path> paths = Candidates(&from_environment);
  std::string tried;
  for (const fs::path& path : paths) {
    const std::string shown = from_environment ? std::string(kModuleEnvVar) + "=" + path.string() : path.string();
    std::error_code error;
    if (!fs::exists(path, error)) {
      tried += (tried.empty() ? "" : "; ") + shown + ": no such file";
      continue;
    }
    // RTLD_LOCAL: GDAL's symbols stay the module's. Never closed: libgdal
    // cleans up when the process unloads it.
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle)
      throw GdalModuleError("cannot load bevforge's GDAL module " + shown + ": " + ::dlerror() +
                            " (an installation problem: rebuild the bevforge_gdal target)");
    auto entry = reinterpret_cast<EntryPoint>(::dlsym(handle, kEntrySymbol));
    if (!entry)
      throw GdalModuleError("bevforge's GDAL module " + shown + " has no " + kEntrySymbol +
                            " (an installation problem: not a bevforge_gdal build)");
    GdalApi* api = entry(kInterfaceVersion);
    if (!api)
      throw GdalModuleError("bevforge's GDAL module " + shown +
                            " comes from another bevforge build (interface version differs): an "
                            "installation problem, rebuild bevforge and bevforge_gdal together");
    return *api;
  }
  const std::string remedy = from_environment
                                 ? std::string("point ") + kModuleEnvVar + " at the built " + kModuleFileName +
                                       ", or unset it to use the one beside the bevforge binary"
                                 : std::string("build the bevforge_gdal target and keep ") + kModuleFileName +
                                       " beside the bevforge binary, or set " + kModuleEnvVar + " to its path";
  throw GdalModuleError(
      "cannot find bevforge's GDAL module, which reading and writing fused maps (fuse, view of a "
      ".tif, splits check --maps) needs: " + tried + ". This is an installation problem: " + remedy);
}

}  // namespace

GdalApi& LoadGdal() {
  // A throwing initialiser leaves it unset: the next call tries again.
  static GdalApi& api = Load();
  return api;
}

}  // namespace bev::gdalio
