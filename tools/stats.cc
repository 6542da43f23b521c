#include <iostream>

#include "core/files.h"
#include "records/class_stats.h"
#include "tools/subcommands.h"

namespace bev::tools {

void RegisterStats(CLI::App& app, Action* action) {
  static std::string dir_storage;
  std::string* dir = &dir_storage;
  CLI::App* stats = app.add_subcommand(
      "stats",
      "Class frequencies over visible cells, the paper's loss weights (sqrt of inverse frequency) "
      "and priors: prints a table, writes <dir>/stats.json and <dir>/stats.yaml");
  stats->add_option("dir", *dir, "A generate output dir (PNG layout or shards; labels.json)")
      ->required()
      ->check(CLI::ExistingDirectory);
  stats->callback([=] {
    *action = [=] {
      bool from_shards = false;
      const records::ClassStats result =
          records::ComputeClassStats(records::CountOutputDir(*dir, &from_shards));
      const std::string source = from_shards ? "shards/manifest.json" : "PNG layout";
      std::cout << "source: " << source << "\n" << records::ClassStatsTable(result);
      WriteFileAtomic(std::filesystem::path(*dir) / "stats.json",
                      records::ClassStatsJson(result, source));
      WriteFileAtomic(std::filesystem::path(*dir) / "stats.yaml", records::ClassStatsYaml(result));
      std::cout << "wrote " << *dir << "/stats.json and stats.yaml\n";
      return 0;
    };
  });
}

}  // namespace bev::tools
