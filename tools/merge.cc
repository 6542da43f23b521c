#include <iostream>

#include "records/shard_manifest.h"
#include "tools/subcommands.h"

namespace bev::tools {

void RegisterMerge(CLI::App& app, Action* action) {
  static std::string out_storage;
  static std::vector<std::string> parts_storage;
  std::string* out = &out_storage;
  std::vector<std::string>* parts = &parts_storage;
  CLI::App* merge = app.add_subcommand(
      "merge",
      "Join the outputs of `generate --partition I/N` runs into one shard index and manifest; "
      "fails (exit 2, naming the key or group) on gaps or duplicates");
  merge->add_option("out", *out, "Merged output dir (gets labels.json and shards/)")->required();
  merge->add_option("parts", *parts, "The partition output dirs")->required()->check(CLI::ExistingDirectory);
  merge->callback([=] {
    *action = [=] {
      const records::MergeReport report =
          records::MergeShardSets(*out, {parts->begin(), parts->end()});
      std::cout << "merged " << report.partitions << " partitions: " << report.shards
                << " shards, " << report.samples << " samples into " << *out << "/shards/\n";
      return 0;
    };
  });
}

}  // namespace bev::tools
