#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/dataset_source.h"
#include "pipeline/label_run.h"
#include "pipeline/name_list.h"

namespace bev::pipeline {

struct ArgoverseGenerateOptions {
  std::filesystem::path root;  // holds <split>/<log>/...
  std::vector<std::string> splits = {"train1", "train2", "train3", "train4", "val"};
  std::filesystem::path map_dir;  // default <root>/map_files
  // Logs to label (empty = every log of the splits); unknown ids name the line.
  std::optional<NameList> log_list;
  // Nearest camera image must lie within this of the LiDAR time (half of 30 Hz).
  std::int64_t max_camera_offset_ns = 1'000'000'000 / 60;
  LabelRunOptions run;
};

// The Argoverse dataset source (DatasetSource): `options.run` is not used
// (GenerateLabels passes the run). For the whole-copy methods (splits) and the
// lookups (view) `splits` is ignored: every folder of the root holding logs.
std::unique_ptr<DatasetSource> MakeArgoverseSource(const ArgoverseGenerateOptions& options);

// Labels every LiDAR sweep x ring camera with an image in time:
// <out>/<split>/<log>/<camera>/<camera>_<image timestamp>.png (the reference's
// layout) and <out>/labels.json. Same guarantees as GenerateNuScenes.
// GenerateLabels over MakeArgoverseSource.
GenerateSummary GenerateArgoverse(const ArgoverseGenerateOptions& options);

}  // namespace bev::pipeline
