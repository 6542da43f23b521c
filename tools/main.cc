#include <malloc.h>

#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>

#include "core/input_error.h"
#include "tools/subcommands.h"

int main(int argc, char** argv) {
  // Keep freed memory for reuse instead of giving it back to the kernel and
  // faulting it in again: every sample allocates and frees buffers of
  // hundreds of KB (trace grids, label images), which glibc would otherwise
  // map and unmap or trim each time; a page fault costs microseconds, in a VM
  // more. 5-10 % of a short run's time; peak memory is unchanged, memory
  // freed late in a run is kept until exit.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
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
