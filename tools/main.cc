#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>

#include "core/input_error.h"
#include "tools/subcommands.h"

int main(int argc, char** argv) {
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
