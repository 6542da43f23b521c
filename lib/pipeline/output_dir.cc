#include "pipeline/output_dir.h"

#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::pipeline {

void PrepareOutputDir(const std::filesystem::path& out_dir,
                      const records::LabelSetDescription& description) {
  std::filesystem::create_directories(out_dir);
  // Checked before anything is touched: a rerun with other options must not
  // sweep, relabel or drop shards of the finished run.
  const std::filesystem::path path = out_dir / "labels.json";
  const std::string wanted = records::LabelSetJson(description);
  const bool exists = std::filesystem::exists(path);
  if (exists && ReadFileText(path) != wanted)
    throw InputError(path, "this output directory holds labels made with other options (or "
                           "another selection, format or shard limits) or by another bevforge "
                           "version; use a new --out (or delete it) instead of mixing them");
  // A killed run leaves temp files (never final names); sweep them.
  std::vector<std::filesystem::path> stale;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(out_dir))
    if (entry.is_regular_file() && IsAtomicTempName(entry.path())) stale.push_back(entry.path());
  for (const auto& stale_path : stale) std::filesystem::remove(stale_path);
  if (!exists) WriteFileAtomic(path, wanted);
}

void WriteFailures(const std::filesystem::path& out_dir, const std::vector<FailedItem>& failures) {
  const std::filesystem::path path = out_dir / "failures.json";
  if (failures.empty()) {
    std::filesystem::remove(path);
    return;
  }
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const FailedItem& f : failures) list.push_back({{"item", f.item}, {"error", f.error}});
  WriteFileAtomic(path, list.dump(2) + "\n");
}

}  // namespace bev::pipeline
