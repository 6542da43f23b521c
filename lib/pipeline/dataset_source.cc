#include "pipeline/dataset_source.h"

#include <atomic>
#include <chrono>

#include "pipeline/generate_argoverse.h"
#include "pipeline/generate_nuscenes.h"

namespace bev::pipeline {

std::unique_ptr<DatasetSource> OpenDatasetSource(const SourceLocation& location) {
  if (location.dataset == "nuscenes") {
    NuScenesGenerateOptions options;
    options.dataroot = location.root;
    options.version = location.version;
    return MakeNuScenesSource(options, location.labels_json);
  }
  if (location.dataset == "argoverse") {
    ArgoverseGenerateOptions options;
    options.root = location.root;
    return MakeArgoverseSource(options);
  }
  return nullptr;
}

GenerateSummary GenerateLabels(DatasetSource& source, const LabelRunOptions& run) {
  CheckRunOptions(run);
  GenerateSummary summary;
  const auto load_start = std::chrono::steady_clock::now();

  // Whole groups (scenes / logs) per partition; group_index keeps each
  // group's place in the unpartitioned order so `bevforge merge` can restore it.
  const std::vector<std::string> group_names = source.SelectGroups(run);
  const std::vector<bool> in_partition = PartitionGroups(group_names, run.shards.partition);
  records::ShardManifest manifest;
  manifest.num_groups_total = group_names.size();
  for (std::size_t g = 0; g < group_names.size(); ++g)
    if (in_partition[g]) manifest.groups.push_back({group_names[g], g});
  source.Open(in_partition, &summary);

  const LabelSpec& spec = run.spec;
  const bool camera_view = spec.is_camera();
  records::LabelSetDescription description =
      DescribeLabels(run, source.dataset(), source.version(), source.cameras(),
                     source.LayoutStem(camera_view));
  const std::vector<std::string> dataset_options = source.DescribeOptions();
  description.options.insert(description.options.end(), dataset_options.begin(),
                             dataset_options.end());
  if (run.semantics == labels::Semantics::kDefault)
    description.options.push_back(VisibilityOption(run.visibility));
  DescribeOutputShape(run, group_names, source.group_unit() + "s", &description);
  PrepareOutputDir(run.out_dir, description);
  summary.load_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - load_start).count();

  labels::LabelContext base_context = BaseLabelContext(run);
  source.ConfigureContext(&base_context);
  const SampleRecordContext record_context = RecordContext(description, source.timestamp_unit());
  const std::string extension = std::string(".") + records::EncodingExtension(spec.encoding());
  const auto path_of_stem = [&](std::filesystem::path stem) {
    return run.out_dir / (stem += extension);
  };

  std::atomic<std::size_t> images_missing{0};
  LabelJobs jobs;
  jobs.count = source.num_items();
  jobs.what = "label " + source.dataset() + " " + source.item_kind();
  jobs.outputs = [&](std::size_t i) {
    const ItemLabels item = source.ItemLabelsOf(i, camera_view);
    // Counted here, not in build(): this runs for skipped items too.
    images_missing += item.images_missing;
    // An unnamed label is never there: the item is built and reports why.
    if (item.unnamed) return std::vector<std::filesystem::path>{run.out_dir / ".missing"};
    std::vector<std::filesystem::path> paths;
    for (const ItemLabel& label : item.labels) paths.push_back(path_of_stem(label.stem));
    return paths;
  };
  jobs.keys = [&](std::size_t i) {
    std::vector<std::string> keys;
    for (const ItemLabel& label : source.ItemLabelsOf(i, camera_view).labels)
      keys.push_back(label.key);
    return keys;
  };
  jobs.build = [&](std::size_t i, labels::LabelStats* stats) {
    const scene::Sample sample = source.BuildSample(i);
    labels::LabelContext context = base_context;
    source.ContextForSample(sample, &context);
    return LabelSampleOutputs(
        sample, source.SampleKey(i), run, context, stats,
        [&](const std::string& key, const scene::Camera* camera) {
          return path_of_stem(source.LabelStem(i, key, camera));
        },
        record_context);
  };
  jobs.name = [&](std::size_t i) { return source.ItemName(i); };
  jobs.group = [&](std::size_t i) { return source.ItemGroup(i); };
  DescribeManifest(description, &manifest);
  jobs.shard_manifest = std::move(manifest);
  jobs.dataset_root = source.root();
  RunLabelJobs(jobs, run, &summary);
  summary.images_missing = images_missing;
  return summary;
}

}  // namespace bev::pipeline
