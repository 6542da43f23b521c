#include "pipeline/generate_nuscenes.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>

#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"
#include "dataset/nuscenes/map_expansion.h"
#include "dataset/nuscenes/sample_builder.h"
#include "dataset/nuscenes/tables.h"

#ifndef BEV_VERSION
#define BEV_VERSION "dev"
#endif

namespace bev::pipeline {
namespace {

namespace nu = bev::dataset::nuscenes;

// The names in scene.json (a small table), to check a scene list line by line
// before the big tables are read.
std::vector<std::string> SceneNames(const std::filesystem::path& dataroot,
                                    const std::string& version) {
  const std::filesystem::path path = dataroot / version / "scene.json";
  nlohmann::json scenes;
  try {
    scenes = nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!scenes.is_array()) throw InputError(path, "not a JSON array of scene records");
  std::vector<std::string> names;
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const auto it = scenes[i].find("name");
    if (!scenes[i].is_object() || it == scenes[i].end() || !it->is_string())
      throw InputError(path, i, "name", "missing");
    names.push_back(*it);
  }
  return names;
}

}  // namespace

GenerateSummary GenerateNuScenes(const NuScenesGenerateOptions& options) {
  const LabelRunOptions& run = options.run;
  GenerateSummary summary;
  const auto load_start = std::chrono::steady_clock::now();

  nu::LoadOptions load;
  if (options.scene_list) {
    RequireKnownNames(*options.scene_list, SceneNames(options.dataroot, options.version), "scene");
    load.scene_names = options.scene_list->names();
  }
  const nu::Tables tables = nu::LoadTables(options.dataroot, options.version, load);

  nu::SampleOptions sample_options;
  if (!run.cameras.empty()) sample_options.cameras = run.cameras;
  sample_options.lidar_sweeps =
      run.semantics == labels::Semantics::kDefault ? options.lidar_sweeps : 0;
  // The requested channels in the canonical order (BuildSample's order too).
  std::vector<std::string> cameras;
  for (const std::string& channel : nu::AllCameraChannels())
    if (std::find(sample_options.cameras.begin(), sample_options.cameras.end(), channel) !=
        sample_options.cameras.end())
      cameras.push_back(channel);

  // Maps only for the locations of the selected scenes, each indexed once.
  nu::MapPolygonsByLocation maps;
  std::map<std::string, std::unique_ptr<geom::PolygonIndex>> map_indices;
  for (nu::Index scene : tables.selected_scenes) {
    if (options.without_map) break;
    const std::string& location = tables.logs[tables.scenes[scene].log].location;
    if (maps.count(location)) continue;
    auto polygons = std::make_shared<const std::vector<scene::MapPolygon>>(
        nu::LoadMapExpansion(nu::MapExpansionPath(tables.dataroot, location)));
    auto index = labels::BuildMapIndex(*polygons);
    summary.map_polygons_invalid += index->num_invalid();
    maps.emplace(location, polygons);
    map_indices.emplace(location, std::move(index));
  }
  sample_options.maps = &maps;

  // Whole scenes per partition; group_index keeps each scene's place in the
  // unpartitioned order so `bevforge merge` can restore it.
  std::vector<std::string> scene_names;
  for (nu::Index scene : tables.selected_scenes) scene_names.push_back(tables.scenes[scene].name);
  const std::vector<bool> in_partition = PartitionGroups(scene_names, run.shards.partition);
  records::ShardManifest manifest;
  manifest.num_groups_total = scene_names.size();
  std::vector<nu::Index> work;
  std::vector<std::size_t> work_group;
  for (std::size_t g = 0; g < tables.selected_scenes.size(); ++g) {
    if (!in_partition[g]) continue;
    manifest.groups.push_back({scene_names[g], g});
    for (nu::Index sample : tables.scenes[tables.selected_scenes[g]].samples) {
      work.push_back(sample);
      work_group.push_back(g);
    }
  }

  records::LabelSetDescription description;
  description.dataset = "nuscenes";
  description.dataset_version = options.version;
  description.semantics = SemanticsName(run.semantics);
  description.tool_version = BEV_VERSION;
  description.layout = "<out>/<camera sample_data token>.png";
  description.grid = run.grid;
  description.classes = kNuScenesClasses;
  description.cameras = cameras;
  description.options = {
      "unmapped=" + std::string(run.unmapped == labels::UnmappedPolicy::kInvalid ? "invalid" : "drop"),
      "min_lidar_points=" + std::to_string(run.min_lidar_points),
      "lidar_sweeps=" + std::to_string(sample_options.lidar_sweeps),
      "boxes=sample annotations at the LiDAR keyframe time",
      std::string("map=") + (options.without_map ? "none (map layers empty)" : "expansion")};
  DescribeOutputShape(run, scene_names, "scenes", &description);
  PrepareOutputDir(run.out_dir, description);
  summary.load_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - load_start).count();

  labels::LabelContext base_context = BaseLabelContext(run, kNuScenesClasses);
  base_context.box_corners = labels::BoxCornerRule::kBottomThroughBevAffine;
  base_context.num_previous_sweeps = sample_options.lidar_sweeps;

  LabelJobs jobs;
  jobs.count = work.size();
  jobs.what = "label nuscenes samples";
  jobs.outputs = [&](std::size_t i) {
    std::vector<std::filesystem::path> paths;
    for (const std::string& channel : cameras) {
      const nu::Index data = tables.SampleDataOf(work[i], channel);
      // Unknown without the record: build() reports the missing keyframe.
      if (data == nu::kNone) return std::vector<std::filesystem::path>{run.out_dir / ".missing"};
      const std::string key = tables.sample_data[data].token.Hex();
      paths.push_back(run.out_dir / (key + ".png"));
    }
    return paths;
  };
  jobs.keys = [&](std::size_t i) {
    std::vector<std::string> keys;
    for (const std::string& channel : cameras) {
      const nu::Index data = tables.SampleDataOf(work[i], channel);
      if (data != nu::kNone) keys.push_back(tables.sample_data[data].token.Hex());
    }
    return keys;
  };
  SampleRecordContext record_context{.dataset_version = options.version,
                                     .semantics = description.semantics,
                                     .tool_version = BEV_VERSION,
                                     .timestamp_unit = "us",
                                     .grid = run.grid,
                                     .classes = kNuScenesClasses};
  jobs.build = [&](std::size_t i, labels::LabelStats* stats) {
    const scene::Sample sample = nu::BuildSample(tables, work[i], sample_options);
    labels::LabelContext context = base_context;
    const auto index = map_indices.find(sample.location);
    context.map_index = index == map_indices.end() ? nullptr : index->second.get();
    std::vector<LabelBits> labels = labels::LabelSample(sample, context, stats);
    std::vector<LabelOutput> outputs;
    for (std::size_t c = 0; c < labels.size(); ++c) {
      const scene::Camera& camera = sample.cameras[c];
      outputs.push_back({run.out_dir / (camera.key + ".png"), std::move(labels[c]), camera.key,
                         run.format.shards ? SampleMetadataJson(sample, camera, record_context) : "",
                         camera.image_path});
    }
    return outputs;
  };
  jobs.name = [&](std::size_t i) { return "sample " + tables.samples[work[i]].token.Hex(); };
  jobs.group = [&](std::size_t i) { return work_group[i]; };
  DescribeManifest(description, &manifest);
  jobs.shard_manifest = std::move(manifest);
  jobs.dataset_root = options.dataroot;
  RunLabelJobs(jobs, run, &summary);
  return summary;
}

}  // namespace bev::pipeline
