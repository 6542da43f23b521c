#include "core/loadable_module.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <system_error>
#include <vector>

namespace bev {
namespace {

namespace fs = std::filesystem;

// Where to look, in order. A set environment variable is the only candidate
// (a wrong override must not be hidden by a module found elsewhere).
std::vector<fs::path> Candidates(const LoadableModule& module, bool* from_environment) {
  const char* override_path = std::getenv(module.env_var.c_str());
  *from_environment = override_path && *override_path;
  if (*from_environment) return {fs::path(override_path)};
  std::vector<fs::path> paths;
  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  if (!error) paths.push_back(exe.parent_path() / module.file_name);
  const fs::path built = module.build_path;
  if (paths.empty() || fs::weakly_canonical(paths[0], error) != fs::weakly_canonical(built, error))
    paths.push_back(built);
  return paths;
}

}  // namespace

void* LoadModuleApi(const LoadableModule& module, int interface_version, std::string* error) {
  const std::string title = "bevforge's " + module.what + " module";
  bool from_environment = false;
  const std::vector<fs::path> paths = Candidates(module, &from_environment);
  std::string tried;
  for (const fs::path& path : paths) {
    const std::string shown = from_environment ? module.env_var + "=" + path.string() : path.string();
    std::error_code exists_error;
    if (!fs::exists(path, exists_error)) {
      tried += (tried.empty() ? "" : "; ") + shown + ": no such file";
      continue;
    }
    // RTLD_LOCAL: what the module links stays its own. Never closed: the
    // libraries it links clean up when the process unloads them.
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      *error = "cannot load " + title + " " + shown + ": " + ::dlerror() +
               " (an installation problem: rebuild the " + module.target + " target)";
      return nullptr;
    }
    using Entry = void* (*)(int);
    auto entry = reinterpret_cast<Entry>(::dlsym(handle, module.entry_symbol.c_str()));
    if (!entry) {
      *error = title + " " + shown + " has no " + module.entry_symbol + " (an installation problem: not a " +
               module.target + " build)";
      return nullptr;
    }
    void* api = entry(interface_version);
    if (!api)
      *error = title + " " + shown +
               " comes from another bevforge build (interface version differs): an installation problem, "
               "rebuild bevforge and " + module.target + " together";
    return api;
  }
  const std::string remedy = from_environment
                                 ? "point " + module.env_var + " at the built " + module.file_name +
                                       ", or unset it to use the one beside the bevforge binary"
                                 : "build the " + module.target + " target and keep " + module.file_name +
                                       " beside the bevforge binary, or set " + module.env_var + " to its path";
  *error = "cannot find " + title + ", which " + module.needed_for + " needs: " + tried +
           ". This is an installation problem: " + remedy;
  return nullptr;
}

}  // namespace bev
