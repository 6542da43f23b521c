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
  CheckRunOptions(run);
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
  std::map<std::string, std::unique_ptr<labels::MapIndex>> map_indices;
  for (nu::Index scene : tables.selected_scenes) {
    if (options.without_map) break;
    const std::string& location = tables.logs[tables.scenes[scene].log].location;
    if (map_indices.count(location)) continue;
    nu::MapLayers map = nu::LoadMapLayers(
        nu::MapExpansionPath(tables.dataroot, location),
        {.polygon_layers = run.spec.layers.MapPolygonSources(),
         .line_layers = run.spec.layers.MapLineSources(),
         .record_fields = run.spec.layers.RecordFilterFields()});
    auto index = std::make_unique<labels::MapIndex>(map.polygons, std::move(map.lines));
    summary.map_polygons_invalid += index->num_invalid();
    map_indices.emplace(location, std::move(index));
  }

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

  const LabelSpec& spec = run.spec;
  records::LabelSetDescription description =
      DescribeLabels(run, "nuscenes", options.version, cameras,
                     spec.is_camera() ? "<out>/<camera sample_data token>" : "<out>/<sample token>");
  description.options.insert(description.options.end(), {
      "unmapped=" + std::string(run.unmapped == labels::UnmappedPolicy::kInvalid ? "invalid" : "drop"),
      "min_lidar_points=" + std::to_string(run.min_lidar_points),
      "lidar_sweeps=" + std::to_string(sample_options.lidar_sweeps),
      "boxes=sample annotations at the LiDAR keyframe time",
      std::string("map=") + (options.without_map ? "none (map layers empty)" : "expansion")});
  if (run.semantics == labels::Semantics::kDefault)
    description.options.push_back(VisibilityOption(run.visibility));
  DescribeOutputShape(run, scene_names, "scenes", &description);
  PrepareOutputDir(run.out_dir, description);
  summary.load_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - load_start).count();

  labels::LabelContext base_context = BaseLabelContext(run);
  base_context.box_corners = labels::BoxCornerRule::kBottomThroughBevAffine;
  base_context.num_previous_sweeps = sample_options.lidar_sweeps;

  LabelJobs jobs;
  jobs.count = work.size();
  jobs.what = "label nuscenes samples";
  const std::string extension = std::string(".") + records::EncodingExtension(spec.encoding());
  jobs.outputs = [&](std::size_t i) {
    std::vector<std::filesystem::path> paths;
    if (!spec.is_camera()) return std::vector{run.out_dir / (tables.samples[work[i]].token.Hex() + extension)};
    for (const std::string& channel : cameras) {
      const nu::Index data = tables.SampleDataOf(work[i], channel);
      // Unknown without the record: build() reports the missing keyframe.
      if (data == nu::kNone) return std::vector<std::filesystem::path>{run.out_dir / ".missing"};
      const std::string key = tables.sample_data[data].token.Hex();
      paths.push_back(run.out_dir / (key + extension));
    }
    return paths;
  };
  jobs.keys = [&](std::size_t i) {
    std::vector<std::string> keys;
    if (!spec.is_camera()) return std::vector{tables.samples[work[i]].token.Hex()};
    for (const std::string& channel : cameras) {
      const nu::Index data = tables.SampleDataOf(work[i], channel);
      if (data != nu::kNone) keys.push_back(tables.sample_data[data].token.Hex());
    }
    return keys;
  };
  const SampleRecordContext record_context = RecordContext(description, "us");
  jobs.build = [&](std::size_t i, labels::LabelStats* stats) {
    const scene::Sample sample = nu::BuildSample(tables, work[i], sample_options);
    labels::LabelContext context = base_context;
    const auto index = map_indices.find(sample.location);
    context.map = index == map_indices.end() ? nullptr : index->second.get();
    return LabelSampleOutputs(
        sample, sample.token, run, context, stats,
        [&](const std::string& key, const scene::Camera*) { return run.out_dir / (key + extension); },
        record_context);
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
