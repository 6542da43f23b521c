#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace bev::tools {

// Each subcommand adds itself to `app` and stores the action to run when it is
// chosen; the action returns the process exit code (0 ok, 2 bad input, 3 some
// items failed, 1 usage/internal).
using Action = std::function<int()>;
void RegisterClasses(CLI::App& app, Action* action);
void RegisterSynth(CLI::App& app, Action* action);
void RegisterSynthArgoverse(CLI::App* synth_subcommand, Action* action);
void RegisterGenerate(CLI::App& app, Action* action);
void RegisterStats(CLI::App& app, Action* action);
void RegisterMerge(CLI::App& app, Action* action);
void RegisterSplits(CLI::App& app, Action* action);
void RegisterView(CLI::App& app, Action* action);
void RegisterEval(CLI::App& app, Action* action);
void RegisterFuse(CLI::App& app, Action* action);

}  // namespace bev::tools
