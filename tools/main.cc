#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <iostream>

#include "core/input_error.h"
#include "tools/subcommands.h"

namespace {

// Grows the heap by 64 MiB now and asks for transparent huge pages there,
// where the system gives them on request (Debian's default, "madvise"): the
// first touch of each 4 KiB page is a page fault, which on a virtual machine
// costs ~8 us (more than parsing the page's JSON), and a run's loading
// touches tens of MB (tables, map files, their parsers). In 2 MiB pages that
// is a few dozen faults: half the page faults of a nuScenes bench run, load
// 0.073 -> 0.045 s, Argoverse labels 12 % faster. Where huge pages are off or
// unknown, madvise does nothing (or fails, ignored) and nothing else changes.
void AdviseHugePagesForTheHeap() {
#if defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
  char* const before = static_cast<char*>(sbrk(0));
  mallopt(M_TOP_PAD, 64 << 20);
  void* volatile probe = malloc(1 << 20);  // volatile: the compiler may not drop the pair
  free(probe);                             // kept by the heap (M_TRIM_THRESHOLD)
  char* const after = static_cast<char*>(sbrk(0));
  const std::uintptr_t first = (reinterpret_cast<std::uintptr_t>(before) + kHugePage - 1) & ~(kHugePage - 1);
  const std::uintptr_t last = reinterpret_cast<std::uintptr_t>(after) & ~(kHugePage - 1);
  if (last > first) madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  // Keep freed memory for reuse instead of giving it back to the kernel and
  // faulting it in again: every sample allocates and frees buffers of
  // hundreds of KB (trace grids, label images), which glibc would otherwise
  // map and unmap or trim each time; a page fault costs microseconds, in a VM
  // more. 5-10 % of a short run's time; peak memory is unchanged, memory
  // freed late in a run is kept until exit.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  AdviseHugePagesForTheHeap();
  mallopt(M_TOP_PAD, 16 << 20);
  CLI::App app{"bevforge: bird's-eye-view ground truth from nuScenes and Argoverse 1.1"};
  app.set_version_flag("--version", std::string("bevforge ") + BEV_VERSION);
  app.require_subcommand(1);
  bev::tools::Action action;
  bev::tools::RegisterClasses(app, &action);
  bev::tools::RegisterSynth(app, &action);
  bev::tools::RegisterGenerate(app, &action);
  bev::tools::RegisterStats(app, &action);
  bev::tools::RegisterMerge(app, &action);
  bev::tools::RegisterSplits(app, &action);
  bev::tools::RegisterView(app, &action);
  bev::tools::RegisterEval(app, &action);
  bev::tools::RegisterFuse(app, &action);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; every usage error exits 1 (as the README
    // says), with CLI11's own message, instead of CLI11's codes 105..114.
    return app.exit(e) == 0 ? 0 : 1;
  }
  try {
    return action ? action() : 1;
  } catch (const bev::InputError& e) {
    std::cerr << "bevforge: " << e.what() << '\n';
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "bevforge: error: " << e.what() << '\n';
    return 1;
  }
}
