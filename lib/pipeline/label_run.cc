#include "pipeline/label_run.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <sstream>

#include "core/files.h"
#include "core/input_error.h"
#include "pipeline/progress.h"
#include "records/label_npy.h"
#include "records/label_png.h"
#include "records/map_vectors_json.h"
#include "records/md5.h"
#include "records/shard_manifest.h"

#ifndef BEV_VERSION
#define BEV_VERSION "dev"
#endif

namespace bev::pipeline {

void RunLabelJobs(const LabelJobs& jobs, const LabelRunOptions& options, GenerateSummary* summary) {
  std::optional<ShardStream> shards;
  if (options.format.shards) {
    std::vector<std::vector<std::string>> item_keys;
    std::vector<std::size_t> item_groups;
    for (std::size_t i = 0; i < jobs.count; ++i) {
      item_keys.push_back(jobs.keys(i));
      item_groups.push_back(jobs.group(i));
    }
    shards.emplace(options.out_dir, jobs.dataset_root, options.shards, std::move(item_keys),
                   std::move(item_groups), jobs.shard_manifest);
  }
  std::atomic<std::size_t> written{0};
  std::atomic<std::size_t> already_done{0};
  std::mutex stats_mutex;
  Progress progress(jobs.what, jobs.count, stderr, options.show_progress);
  const GridSpec grid = options.spec.label_grid();
  const records::LabelEncoding encoding = options.spec.encoding();
  const std::string label_member =
      std::string("labels.") + records::EncodingExtension(encoding);
  const int max_bit = options.spec.layers.invalid_bit();
  const auto is_complete = [&](const std::filesystem::path& path) {
    return encoding == records::LabelEncoding::kPng16 ? records::IsCompleteLabelPng(path, grid)
                                                      : records::IsCompleteLabelNpy(path, grid, max_bit);
  };
  const auto start = std::chrono::steady_clock::now();

  const auto label_item = [&](std::size_t i) {
    const std::vector<std::filesystem::path> paths = jobs.outputs(i);
    bool complete = !shards || shards->ItemPacked(i);
    if (options.format.png)
      for (const auto& path : paths)
        if (!(complete = complete && is_complete(path) &&
                         (!options.vectors || std::filesystem::is_regular_file(std::filesystem::symlink_status(records::VectorsPathOf(path))))))
          break;
    if (complete) {
      already_done += paths.size();
      if (shards) shards->SubmitNothing(i);
      return ItemOutcome::kSkipped;
    }
    labels::LabelStats stats;
    std::vector<LabelOutput> outputs = jobs.build(i, &stats);
    std::vector<records::ShardSample> samples;
    for (LabelOutput& output : outputs) {
      // The vectors first: a label on disk vouches for its vectors on resume.
      if (options.format.png && options.vectors)
        WriteFileAtomic(records::VectorsPathOf(output.path), output.vectors_json,
                        Durability::kProcessCrashSafe);
      if (options.format.png)
        WriteFileAtomic(output.path, output.encoded, Durability::kProcessCrashSafe);
      if (shards) {
        records::ShardSample sample{output.key, {}};
        sample.members.push_back({label_member, std::move(output.encoded)});
        sample.members.push_back(
            {"json", std::vector<std::uint8_t>(output.metadata_json.begin(), output.metadata_json.end())});
        if (options.vectors)
          sample.members.push_back({"vectors.json", std::vector<std::uint8_t>(output.vectors_json.begin(),
                                                                              output.vectors_json.end())});
        if (shards->embeds_images())
          for (const EmbeddedImage& image : output.images)
            sample.members.push_back({image.member, shards->ImageBytes(image.path)});
        samples.push_back(std::move(sample));
      }
    }
    if (shards) shards->Submit(i, std::move(samples));
    written += outputs.size();
    std::lock_guard lock(stats_mutex);
    summary->stats += stats;
    return ItemOutcome::kDone;
  };
  const ParallelReport report = RunParallel(
      jobs.count,
      [&](std::size_t i) {
        try {
          return label_item(i);
        } catch (...) {
          // Its keys are missing from the shards; the stream moves on.
          if (shards) shards->SubmitNothing(i);
          throw;
        }
      },
      options.parallel, [&] { progress.Advance(); });
  progress.Finish();

  summary->items = jobs.count;
  summary->label_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary->labels_written = written;
  summary->labels_already_done = already_done;
  summary->items_failed = report.failed;
  summary->interrupted = report.interrupted;
  for (const ItemFailure& failure : report.failures)
    summary->failures.push_back({jobs.name(failure.index), failure.message, failure.bad_input});
  WriteFailures(options.out_dir, summary->failures);
  const bool stopped_by_signal = summary->interrupted && summary->items_failed == 0;
  if (shards && !stopped_by_signal) summary->shards = shards->Finish();
}

std::string FormatSummary(const GenerateSummary& s) {
  std::ostringstream out;
  const double rate = s.label_seconds > 0 ? s.labels_written / s.label_seconds : 0.0;
  out << "items (samples/sweeps): " << s.items << "\n"
      << "labels written:     " << s.labels_written << "\n"
      << "labels already done (verified, skipped): " << s.labels_already_done << "\n"
      << "items failed:       " << s.items_failed << "\n";
  if (s.images_missing > 0)
    out << "camera images missing (none within the time limit, skipped): " << s.images_missing
        << "\n";
  out << "map polygons invalid (skipped, as the reference does; --compat bevfusion keeps drivable_area's, "
         "as the devkit does): "
      << s.map_polygons_invalid << "\n";
  if (s.stats.map_geometries_unclipped > 0)
    out << "map geometries GEOS could not clip (drawn nowhere; the devkit raises on them): "
        << s.stats.map_geometries_unclipped << "\n";
  out
      << "boxes drawn:        " << s.stats.boxes_drawn << " (unmapped " << s.stats.boxes_unmapped
      << ", dropped for few LiDAR points " << s.stats.boxes_dropped_few_points << ")\n"
      << "load time:          " << s.load_seconds << " s\n"
      << "label time:         " << s.label_seconds << " s (" << rate << " labels/s)\n";
  if (s.shards.shards_written + s.shards.shards_kept > 0 || s.shards.missing > 0)
    out << "shards:             " << s.shards.shards_written << " written, " << s.shards.shards_kept
        << " kept from an earlier run, " << s.shards.samples << " samples ("
        << s.shards.missing << " missing) in " << s.shards.seconds << " s\n";
  if (s.interrupted && s.items_failed == 0)
    out << "INTERRUPTED: rerun the same command to finish (finished labels are kept)\n";
  for (std::size_t i = 0; i < s.failures.size() && i < 10; ++i)
    out << "failed " << s.failures[i].item << ": " << s.failures[i].error << "\n";
  if (s.failures.size() > 10) out << "... " << s.failures.size() - 10 << " more in failures.json\n";
  return out.str();
}

int SummaryExitCode(const GenerateSummary& summary, bool keep_going) {
  if (summary.items_failed > 0) {
    if (keep_going) return 3;
    // The run stopped at its first failure: the failure's own code.
    return summary.failures.empty() || summary.failures.front().bad_input ? 2 : 1;
  }
  return summary.interrupted ? 130 : 0;
}

std::string FailureReport(const GenerateSummary& summary, bool keep_going) {
  if (summary.failures.empty()) return "";
  const FailedItem& first = summary.failures.front();
  if (!keep_going) return "bevforge: " + first.item + ": " + first.error + "\n";
  return "bevforge: " + std::to_string(summary.failures.size()) +
         " item(s) failed (listed in failures.json), first " + first.item + ": " + first.error +
         "\n";
}

labels::LabelContext BaseLabelContext(const LabelRunOptions& options) {
  labels::LabelContext context;
  context.semantics = options.semantics;
  context.layers = &options.spec.layers;
  context.fov_of_cameras = options.fov_of_cameras;
  context.unmapped = options.unmapped;
  context.min_lidar_points = options.min_lidar_points;
  context.trace.rule = options.visibility;
  return context;
}

std::string VisibilityOption(visibility::VisibilityRule rule) {
  // "objects-hit-observed": the footprint of a box the keyframe LiDAR hit is
  // observed; "shadow-spread-N": an obstacle's shadow covers N azimuth bins on
  // either side (TraceOptions::shadow_spread_bins); "ego-returns-ignored-Xcm": returns
  // within X cm of the LiDAR are not used (TraceOptions::ego_return_radius_m).
  // Outputs before any of them differ, so a rerun into one is refused.
  const visibility::TraceOptions defaults;
  return rule == visibility::VisibilityRule::kShadow
             ? "visibility=shadow,objects-hit-observed,shadow-spread-" +
                   std::to_string(defaults.shadow_spread_bins) + ",ego-returns-ignored-" +
                   std::to_string(std::lround(defaults.ego_return_radius_m * 100)) + "cm"
             : "visibility=ground-trace,objects-hit-observed";
}

namespace {

// BEVFusion's protocol (views-and-layers.md) is defined for a square patch
// centred on the LiDAR and for map layers; anything else has no reference.
void CheckBevfusionOptions(const LabelRunOptions& options) {
  const LabelSpec& spec = options.spec;
  if (spec.is_camera() || spec.frame != geom::ViewFrame::kLidar)
    throw std::invalid_argument("--compat bevfusion reproduces BEVFusion's map targets: it needs --view lidar "
                                "(the bevfusion-map preset)");
  const geom::GroundGrid& g = spec.ground;
  if (g.x_min_m != -g.x_max_m || g.y_min_m != -g.y_max_m || g.x_max_m != g.y_max_m)
    throw std::invalid_argument("--compat bevfusion needs a square extent centred on the LiDAR "
                                "(-a,a,-a,a), as BEVFusion's xbound = ybound");
  for (const Layer& layer : spec.layers.layers)
    if (!layer.sources.boxes.empty() || !layer.sources.rasters.empty() ||
        !layer.sources.map_polygon_boundaries.empty() || !layer.sources.where.empty())
      throw std::invalid_argument("--compat bevfusion draws whole map polygon and line layers only; layer '" +
                                  layer.name + "' takes boxes, rasters, outlines or record filters");
  if (options.fov_of_cameras)
    throw std::invalid_argument("--compat bevfusion has no INVALID cells: --fov cameras does not apply");
}

}  // namespace

void CheckRunOptions(const LabelRunOptions& options) {
  if (options.semantics == labels::Semantics::kRoddick && !options.spec.is_camera())
    throw std::invalid_argument(
        "--compat roddick reproduces the paper's camera labels: it needs the camera view");
  const auto& layers = options.spec.layers.layers;
  if (options.semantics == labels::Semantics::kRoddick &&
      std::any_of(layers.begin(), layers.end(), [](const Layer& l) { return l.sources.draws_lines(); }))
    throw std::invalid_argument(
        "--compat roddick has no map lines or outlines: the reference scripts draw polygons and boxes only");
  if (options.semantics == labels::Semantics::kBevfusion) CheckBevfusionOptions(options);
  if (options.fov_of_cameras && options.spec.is_camera())
    throw std::invalid_argument("--fov cameras is for ego/lidar views (a camera view has its own)");
  if (options.vectors && options.spec.is_camera())
    throw std::invalid_argument("--vectors is for ego/lidar views (--preset hdmapnet, bevfusion-map, lss)");
  const int points = options.vector_options.points_per_element;
  if (points != 0 && !options.vectors) throw std::invalid_argument("--vector-points needs --vectors");
  if (points != 0 && points < 2) throw std::invalid_argument("--vector-points: at least 2 points");
}

records::LabelSetDescription DescribeLabels(const LabelRunOptions& options,
                                            const std::string& dataset,
                                            const std::string& dataset_version,
                                            const std::vector<std::string>& cameras,
                                            const std::string& layout_stem) {
  const LabelSpec& spec = options.spec;
  records::LabelSetDescription d;
  d.dataset = dataset;
  d.dataset_version = dataset_version;
  d.semantics = SemanticsName(options.semantics);
  d.tool_version = BEV_VERSION;
  d.layout = layout_stem + "." + records::EncodingExtension(spec.encoding());
  d.grid = spec.camera_grid;
  d.layers = spec.layers;
  d.cameras = cameras;
  if (!spec.is_paper_label()) {
    d.view = records::LabelSetDescription::View{
        .preset = spec.preset, .frame = spec.frame, .ground = spec.ground, .camera_grid = spec.camera_grid};
    if (!spec.is_camera())
      d.options.push_back(std::string("fov=") + (options.fov_of_cameras ? "cameras" : "none"));
    // Only when asked for: labels.json of a run without vectors is unchanged.
    if (options.vectors)
      d.options.push_back("vectors=" + (options.vector_options.points_per_element >= 2
                                            ? std::to_string(options.vector_options.points_per_element) + " points"
                                            : std::string("as clipped")));
  }
  return d;
}

SampleRecordContext RecordContext(const records::LabelSetDescription& description,
                                  const std::string& timestamp_unit) {
  std::optional<records::LabelSetDescription::View> ground_view;
  if (description.view && description.view->frame != geom::ViewFrame::kCamera)
    ground_view = description.view;
  // A prvalue: the context holds a once_flag and cannot be moved.
  return SampleRecordContext{.dataset_version = description.dataset_version,
                             .semantics = description.semantics,
                             .tool_version = description.tool_version,
                             .timestamp_unit = timestamp_unit,
                             .grid = description.grid,
                             .classes = description.layers.LayerNames(),
                             .view = ground_view,
                             .encoding = description.encoding()};
}

namespace {

// <key>.vectors.json of a ground view: the map's elements in the view (none
// without a map), named by the layer set.
std::string VectorsJson(const std::string& key, const LabelSpec& spec, const labels::LabelContext& context,
                        const geom::View& view, const labels::VectorOptions& vector_options) {
  std::vector<records::VectorElement> elements;
  if (context.map != nullptr)
    for (labels::MapElement& e : labels::MapVectorsInView(*context.map, spec.layers, view, vector_options))
      elements.push_back({spec.layers.layers[e.layer].name, e.layer, e.line.closed, std::move(e.line.points),
                          std::move(e.tokens)});
  const records::VectorsHeader header{.frame = spec.frame,
                                      .x_min_m = spec.ground.x_min_m,
                                      .x_max_m = spec.ground.x_max_m,
                                      .y_min_m = spec.ground.y_min_m,
                                      .y_max_m = spec.ground.y_max_m,
                                      .classes = spec.layers.LayerNames(),
                                      .points_per_element = vector_options.points_per_element};
  return records::MapVectorsJson(key, header, elements);
}

}  // namespace

std::vector<LabelOutput> LabelSampleOutputs(
    const scene::Sample& sample, const std::string& sample_key, const LabelRunOptions& options,
    const labels::LabelContext& context, labels::LabelStats* stats,
    const std::function<std::filesystem::path(const std::string&, const scene::Camera*)>& path_of,
    const SampleRecordContext& records) {
  const LabelSpec& spec = options.spec;
  const int num_cameras = static_cast<int>(sample.cameras.size());
  std::vector<geom::View> views;
  std::vector<int> view_cameras;
  if (spec.is_camera()) {
    for (int c = 0; c < num_cameras; ++c) {
      views.push_back(labels::CameraViewOf(sample, c, spec.camera_grid));
      view_cameras.push_back(c);
    }
  } else {
    views.push_back(labels::GroundViewOf(sample, spec.frame, spec.ground));
    view_cameras.push_back(-1);
  }
  const labels::SampleLabeler labeler(sample, context, views, stats, view_cameras);
  const records::LabelEncoding encoding = spec.encoding();
  const auto encode = [&](int view, int camera) {
    if (encoding == records::LabelEncoding::kPng16)
      return records::EncodeLabelPng(labeler.Label<std::uint16_t>(view, camera));
    return records::EncodeLabelNpy(labeler.Label<std::uint64_t>(view, camera), encoding);
  };
  std::vector<LabelOutput> outputs;
  if (spec.is_camera()) {
    for (int c = 0; c < num_cameras; ++c) {
      const scene::Camera& camera = sample.cameras[c];
      outputs.push_back({path_of(camera.key, &camera), encode(c, c), camera.key,
                         options.format.shards ? SampleMetadataJson(sample, camera, records) : "",
                         "", {{"jpg", camera.image_path}}});
    }
  } else {
    LabelOutput output{path_of(sample_key, nullptr), encode(0, -1), sample_key,
                       options.format.shards
                           ? GroundSampleMetadataJson(sample, sample_key, views[0], records)
                           : "",
                       options.vectors ? VectorsJson(sample_key, spec, context, views[0], options.vector_options)
                                       : "",
                       {}};
    // One member per camera, named by its channel: webdataset decodes by the
    // last extension, so <key>.CAM_FRONT.jpg is a JPEG.
    for (const scene::Camera& camera : sample.cameras)
      output.images.push_back({camera.channel + ".jpg", camera.image_path});
    outputs.push_back(std::move(output));
  }
  return outputs;
}

void DescribeOutputShape(const LabelRunOptions& run, const std::vector<std::string>& group_names,
                         const std::string& group_kind, records::LabelSetDescription* description) {
  std::vector<std::string> sorted = group_names;
  std::sort(sorted.begin(), sorted.end());
  std::string joined;
  for (const std::string& name : sorted) joined += name + "\n";
  std::vector<std::string>& options = description->options;
  options.push_back(group_kind + "=" + std::to_string(sorted.size()) + " (md5 of the sorted names " +
                    records::Md5Hex({reinterpret_cast<const std::uint8_t*>(joined.data()), joined.size()}) +
                    ")");
  options.push_back(std::string("format=") + (run.format.png ? "png" : "") +
                    (run.format.png && run.format.shards ? "," : "") +
                    (run.format.shards ? "shards" : ""));
  if (!run.format.shards) return;
  options.push_back("shard_samples=" + std::to_string(run.shards.limits.max_samples));
  options.push_back("shard_bytes=" + std::to_string(run.shards.limits.max_bytes));
  options.push_back(std::string("embed_images=") + (run.shards.embed_images ? "yes" : "no"));
  options.push_back("split=" + run.shards.split);
  options.push_back("partitions=" + std::to_string(run.shards.partition.count));
  const std::filesystem::path manifest_path = run.out_dir / "shards" / "manifest.json";
  if (!std::filesystem::exists(manifest_path)) return;
  const records::ShardManifest manifest = records::ReadShardManifest(manifest_path);
  if (manifest.partition_index != run.shards.partition.index ||
      manifest.partition_count != run.shards.partition.count)
    throw InputError(manifest_path, "partition", "index",
                     "this output directory holds partition " +
                         std::to_string(manifest.partition_index) + "/" +
                         std::to_string(manifest.partition_count) + ", not " +
                         std::to_string(run.shards.partition.index) + "/" +
                         std::to_string(run.shards.partition.count) +
                         "; use a new --out for each partition");
}

std::string SemanticsName(labels::Semantics semantics) {
  switch (semantics) {
    case labels::Semantics::kDefault:
      return "bevforge";
    case labels::Semantics::kRoddick:
      return "roddick";
    case labels::Semantics::kBevfusion:
      return "bevfusion";
  }
  return "bevforge";
}

}  // namespace bev::pipeline
