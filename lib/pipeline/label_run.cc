#include "pipeline/label_run.h"

#include <atomic>
#include <chrono>
#include <mutex>
#include <optional>
#include <sstream>

#include "core/files.h"
#include "pipeline/progress.h"
#include "records/label_png.h"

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
  const auto start = std::chrono::steady_clock::now();

  const auto label_item = [&](std::size_t i) {
    const std::vector<std::filesystem::path> paths = jobs.outputs(i);
    bool complete = !shards || shards->ItemPacked(i);
    if (options.format.png)
      for (const auto& path : paths)
        if (!(complete = complete && records::IsCompleteLabelPng(path, options.grid))) break;
    if (complete) {
      already_done += paths.size();
      if (shards) shards->SubmitNothing(i);
      return ItemOutcome::kSkipped;
    }
    labels::LabelStats stats;
    std::vector<LabelOutput> outputs = jobs.build(i, &stats);
    std::vector<records::ShardSample> samples;
    for (LabelOutput& output : outputs) {
      std::vector<std::uint8_t> png = records::EncodeLabelPng(output.label);
      if (options.format.png) records::WriteEncodedLabelPng(output.path, png);
      if (shards) {
        records::ShardSample sample{output.key, {}};
        sample.members.push_back({"labels.png", std::move(png)});
        sample.members.push_back(
            {"json", std::vector<std::uint8_t>(output.metadata_json.begin(), output.metadata_json.end())});
        if (shards->embeds_images())
          sample.members.push_back({"jpg", shards->ImageBytes(output.image_path)});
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
    summary->failures.push_back({jobs.name(failure.index), failure.message});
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
  out << "map polygons invalid (skipped, as the reference does): " << s.map_polygons_invalid
      << "\n"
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

int SummaryExitCode(const GenerateSummary& summary) {
  if (summary.items_failed > 0) return 3;
  return summary.interrupted ? 130 : 0;
}

labels::LabelContext BaseLabelContext(const LabelRunOptions& options, const ClassList& classes) {
  labels::LabelContext context;
  context.grid = options.grid;
  context.semantics = options.semantics;
  context.classes = classes;
  context.unmapped = options.unmapped;
  context.min_lidar_points = options.min_lidar_points;
  context.trace.rule = options.visibility;
  return context;
}

std::string VisibilityOption(visibility::VisibilityRule rule) {
  return rule == visibility::VisibilityRule::kShadow ? "visibility=shadow"
                                                     : "visibility=ground-trace";
}

std::string SemanticsName(labels::Semantics semantics) {
  return semantics == labels::Semantics::kDefault ? "bevforge" : "roddick";
}

}  // namespace bev::pipeline
