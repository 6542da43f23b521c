#include "pipeline/generate_argoverse.h"

#include <algorithm>
#include <stdexcept>
#include <atomic>
#include <chrono>

#include "core/input_error.h"
#include "dataset/argoverse/log.h"

#ifndef BEV_VERSION
#define BEV_VERSION "dev"
#endif

namespace bev::pipeline {
namespace {

namespace av = bev::dataset::argoverse;

struct SweepItem {
  std::size_t log = 0;  // into the opened logs
  std::int64_t lidar_timestamp_ns = 0;
};

std::filesystem::path LabelPath(const std::filesystem::path& out, const av::Log& log,
                                const std::string& camera, std::int64_t image_timestamp_ns,
                                const std::string& extension) {
  return out / log.split / log.log_id / camera /
         (camera + "_" + std::to_string(image_timestamp_ns) + extension);
}

}  // namespace

GenerateSummary GenerateArgoverse(const ArgoverseGenerateOptions& options) {
  const LabelRunOptions& run = options.run;
  CheckRunOptions(run);
  if (run.vectors)
    throw std::invalid_argument("--vectors: the Argoverse reader has no vector map (nuScenes only)");
  GenerateSummary summary;
  const auto load_start = std::chrono::steady_clock::now();

  // Logs of every split, sorted by split then id, so work order never depends
  // on the file system.
  std::vector<std::pair<std::string, std::string>> split_logs;
  std::vector<std::string> all_ids;
  for (const std::string& split : options.splits)
    for (const std::string& id : av::ListLogIds(options.root, split)) {
      split_logs.emplace_back(split, id);
      all_ids.push_back(id);
    }
  if (split_logs.empty())
    throw InputError(options.root, "no Argoverse logs under the splits given (--splits)");
  if (options.log_list) {
    RequireKnownNames(*options.log_list, all_ids, "log");
    const std::vector<std::string> wanted = options.log_list->names();
    std::erase_if(split_logs, [&](const auto& entry) {
      return std::find(wanted.begin(), wanted.end(), entry.second) == wanted.end();
    });
  }

  av::SampleOptions sample_options;
  sample_options.max_camera_offset_ns = options.max_camera_offset_ns;
  if (!run.cameras.empty()) {
    for (const std::string& camera : run.cameras)
      if (std::find(av::kRingCameras.begin(), av::kRingCameras.end(), camera) ==
          av::kRingCameras.end())
        throw std::invalid_argument("unknown Argoverse ring camera '" + camera + "'");
    sample_options.cameras.clear();
    for (std::string_view camera : av::kRingCameras)  // keep the reference's order
      if (std::find(run.cameras.begin(), run.cameras.end(), camera) != run.cameras.end())
        sample_options.cameras.emplace_back(camera);
  }

  // Whole logs per partition; group_index keeps each log's place in the
  // unpartitioned order so `bevforge merge` can restore it.
  std::vector<std::string> log_names;
  for (const auto& entry : split_logs) log_names.push_back(entry.second);
  const std::vector<bool> in_partition = PartitionGroups(log_names, run.shards.partition);
  records::ShardManifest manifest;
  manifest.num_groups_total = log_names.size();
  std::vector<av::Log> logs;
  std::vector<std::size_t> log_group;  // per opened log
  std::vector<SweepItem> work;
  for (std::size_t g = 0; g < split_logs.size(); ++g) {
    if (!in_partition[g]) continue;
    const auto& [split, id] = split_logs[g];
    manifest.groups.push_back({id, g});
    logs.push_back(av::OpenLog(options.root, split, id));
    log_group.push_back(g);
    for (std::int64_t ts : logs.back().lidar_timestamps_ns) work.push_back({logs.size() - 1, ts});
  }
  av::CityMaps maps(options.map_dir.empty() ? options.root / "map_files" : options.map_dir);

  const LabelSpec& spec = run.spec;
  records::LabelSetDescription description = DescribeLabels(
      run, "argoverse", "argoverse-1.1", sample_options.cameras,
      spec.is_camera() ? "<out>/<split>/<log>/<camera>/<camera>_<image timestamp>"
                       : "<out>/<split>/<log>/<log>_<lidar timestamp>");
  description.options.insert(description.options.end(), {
      "unmapped=" + std::string(run.unmapped == labels::UnmappedPolicy::kInvalid ? "invalid" : "drop"),
      "max_camera_offset_ns=" + std::to_string(options.max_camera_offset_ns),
      "drivable_area=" + std::string(run.semantics == labels::Semantics::kDefault
                                         ? "bilinear, threshold 0.5, cell centres"
                                         : "cubic B-spline at cell corners (reference)")});
  if (run.semantics == labels::Semantics::kDefault)
    description.options.push_back(VisibilityOption(run.visibility));
  DescribeOutputShape(run, log_names, "logs", &description);
  PrepareOutputDir(run.out_dir, description);
  summary.load_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - load_start).count();

  labels::PreparedRasters prepared_rasters;  // the spline of each city, once
  labels::LabelContext context = BaseLabelContext(run);
  context.prepared_rasters = &prepared_rasters;
  context.box_corners = run.semantics == labels::Semantics::kRoddick
                            ? labels::BoxCornerRule::kTopThroughExtrinsic
                            : labels::BoxCornerRule::kBottomThroughBevAffine;

  const SampleRecordContext record_context = RecordContext(description, "ns");
  const std::string extension = std::string(".") + records::EncodingExtension(spec.encoding());
  // An ego/lidar label of sweep i: one per sweep, beside the log's cameras.
  const auto sweep_key = [&](std::size_t i) {
    return logs[work[i].log].log_id + "_" + std::to_string(work[i].lidar_timestamp_ns);
  };
  const auto sweep_path = [&](std::size_t i) {
    const av::Log& log = logs[work[i].log];
    return run.out_dir / log.split / log.log_id / (sweep_key(i) + extension);
  };
  // The images of item i: (camera, image timestamp), in camera order.
  const auto images_of = [&](std::size_t i) {
    const av::Log& log = logs[work[i].log];
    std::vector<std::pair<std::string, std::int64_t>> images;
    for (const std::string& camera : sample_options.cameras) {
      const auto it = log.camera_timestamps_ns.find(camera);
      const auto image_ts =
          it == log.camera_timestamps_ns.end()
              ? std::nullopt
              : av::NearestTimestamp(it->second, work[i].lidar_timestamp_ns,
                                     options.max_camera_offset_ns);
      if (image_ts) images.emplace_back(camera, *image_ts);
    }
    return images;
  };
  // scene::Camera::key of the Argoverse reader.
  const auto key_of = [&](const av::Log& log, const std::string& camera, std::int64_t ts) {
    return log.log_id + "_" + camera + "_" + std::to_string(ts);
  };

  std::atomic<std::size_t> images_missing{0};
  LabelJobs jobs;
  jobs.count = work.size();
  jobs.what = "label argoverse sweeps";
  jobs.outputs = [&](std::size_t i) {
    const av::Log& log = logs[work[i].log];
    std::vector<std::filesystem::path> paths;
    if (!spec.is_camera()) return std::vector{sweep_path(i)};
    for (const auto& [camera, ts] : images_of(i))
      paths.push_back(LabelPath(run.out_dir, log, camera, ts, extension));
    // Counted here, not in build(): this runs for skipped items too.
    images_missing += sample_options.cameras.size() - paths.size();
    return paths;
  };
  jobs.build = [&](std::size_t i, labels::LabelStats* stats) {
    const av::Log& log = logs[work[i].log];
    const scene::Sample sample =
        av::BuildSample(log, work[i].lidar_timestamp_ns, sample_options, &maps, nullptr);
    return LabelSampleOutputs(
        sample, sweep_key(i), run, context, stats,
        [&](const std::string&, const scene::Camera* camera) {
          return camera != nullptr
                     ? LabelPath(run.out_dir, log, camera->channel, camera->timestamp, extension)
                     : sweep_path(i);
        },
        record_context);
  };
  jobs.keys = [&](std::size_t i) {
    std::vector<std::string> keys;
    if (!spec.is_camera()) return std::vector{sweep_key(i)};
    for (const auto& [camera, ts] : images_of(i)) keys.push_back(key_of(logs[work[i].log], camera, ts));
    return keys;
  };
  jobs.name = [&](std::size_t i) {
    return "log " + logs[work[i].log].log_id + " sweep " +
           std::to_string(work[i].lidar_timestamp_ns);
  };
  jobs.group = [&](std::size_t i) { return log_group[work[i].log]; };
  DescribeManifest(description, &manifest);
  jobs.shard_manifest = std::move(manifest);
  jobs.dataset_root = options.root;
  RunLabelJobs(jobs, run, &summary);
  summary.images_missing = images_missing;
  return summary;
}

}  // namespace bev::pipeline
