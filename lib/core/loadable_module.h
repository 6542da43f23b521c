#pragma once

#include <stdexcept>
#include <string>

namespace bev {

// A part of bevforge built as its own shared object beside the binary and
// dlopened when first needed (gdalio/gdal_io.h, drawing/drawing.h): what it
// links is then loaded only by the runs that use it. How to find it, and the
// words its error messages use.
struct LoadableModule {
  std::string what;          // "GDAL": messages say "bevforge's GDAL module"
  std::string file_name;     // "libbevforge_gdal.so"
  std::string env_var;       // when set, the one file to load instead of searching
  std::string build_path;    // where this build put it
  std::string target;        // its build target, for the remedies
  std::string needed_for;    // "reading and writing fused maps (...)"
  std::string entry_symbol;  // extern "C" void* <entry_symbol>(int interface_version)
};

// Looks for the module in $env_var when set, else beside the running
// executable, then at build_path; dlopens the first that exists (RTLD_NOW |
// RTLD_LOCAL, never closed) and returns what its entry symbol returns for
// `interface_version`. On failure returns nullptr and sets *error to a
// message naming every file tried and why each failed, and calling it an
// installation problem.
void* LoadModuleApi(const LoadableModule& module, int interface_version, std::string* error);

// LoadModuleApi's result as the module's API, or Error(the message) thrown.
template <typename Api, typename Error = std::runtime_error>
Api& LoadModuleOrThrow(const LoadableModule& module, int interface_version) {
  std::string error;
  void* api = LoadModuleApi(module, interface_version, &error);
  if (api == nullptr) throw Error(error);
  return *static_cast<Api*>(api);
}

}  // namespace bev
