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
  CLI11_PARSE(app, argc, argv);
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
