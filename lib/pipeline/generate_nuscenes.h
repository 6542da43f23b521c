#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/dataset_source.h"
#include "pipeline/label_run.h"
#include "pipeline/name_list.h"

namespace bev::pipeline {

struct NuScenesGenerateOptions {
  std::filesystem::path dataroot;
  std::string version = "v1.0-trainval";
  // Scenes to label (empty = every scene of the version). Names are checked
  // against scene.json; an unknown one is an error naming the list's line.
  std::optional<NameList> scene_list;
  int lidar_sweeps = 0;
  // Leave the map layers empty instead of reading maps/expansion/ (for
  // dataroots without the map expansion pack). Recorded in labels.json.
  bool without_map = false;  // previous sweeps accumulated for visibility (default semantics)
  LabelRunOptions run;
};

// The nuScenes dataset source (DatasetSource): `options.run` is not used
// (GenerateLabels passes the run). `labels_json` names where the version came
// from, for the error when it is empty.
std::unique_ptr<DatasetSource> MakeNuScenesSource(const NuScenesGenerateOptions& options,
                                                  const std::filesystem::path& labels_json = {});

// Throws std::invalid_argument for a --cameras name that is no nuScenes
// camera channel (before anything is read or written).
void CheckNuScenesCameras(const std::vector<std::string>& cameras);

// Labels every camera keyframe image of the selected scenes:
// <out>/<camera sample_data token>.png (records/label_png.h) and
// <out>/labels.json. Resumable: labels already complete are verified and
// skipped; every file is written under a temp name and renamed. Failures
// (bad inputs) are listed in <out>/failures.json; without keep_going the run
// stops at the first one. Throws InputError for problems that stop the whole
// run (bad tables, unreadable map, an out dir made with other options).
// GenerateLabels over MakeNuScenesSource.
GenerateSummary GenerateNuScenes(const NuScenesGenerateOptions& options);

}  // namespace bev::pipeline
