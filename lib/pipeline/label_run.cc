#include "pipeline/label_run.h"

#include <atomic>
#include <chrono>
#include <mutex>
#include <sstream>

#include "core/files.h"
#include "pipeline/progress.h"
#include "records/label_png.h"

namespace bev::pipeline {
namespace {

// Staged JSON is written without fdatasync; after a power loss it may exist
// but be empty, and then the sample is labelled again.
bool IsNonEmptyFile(const std::filesystem::path& path) {
  std::error_code error;
  const auto size = std::filesystem::file_size(path, error);
  return !error && size > 0;
}

}  // namespace

void RunLabelJobs(const LabelJobs& jobs, const LabelRunOptions& options, GenerateSummary* summary) {
  std::atomic<std::size_t> written{0};
  std::atomic<std::size_t> already_done{0};
  std::mutex stats_mutex;
  Progress progress(jobs.what, jobs.count, stderr, options.show_progress);
  const auto start = std::chrono::steady_clock::now();

  const ParallelReport report = RunParallel(
      jobs.count,
      [&](std::size_t i) {
        const std::vector<std::filesystem::path> paths = jobs.outputs(i);
        bool complete = true;
        for (const auto& path : paths)
          if (!(complete = records::IsCompleteLabelPng(path, options.grid))) break;
        if (complete && options.format.shards)
          for (const std::string& key : jobs.keys(i))
            if (!(complete = IsNonEmptyFile(StagedJsonPath(options.out_dir, key)))) break;
        if (complete) {
          already_done += paths.size();
          return ItemOutcome::kSkipped;
        }
        labels::LabelStats stats;
        const std::vector<LabelOutput> outputs = jobs.build(i, &stats);
        for (const LabelOutput& output : outputs) {
          records::WriteLabelPng(output.path, output.label);
          // Written after the PNG: its presence marks the staged sample complete.
          if (options.format.shards)
            WriteFileAtomic(StagedJsonPath(options.out_dir, output.key), output.metadata_json,
                            Durability::kProcessCrashSafe);
        }
        written += outputs.size();
        std::lock_guard lock(stats_mutex);
        summary->stats += stats;
        return ItemOutcome::kDone;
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
  return context;
}

std::string SemanticsName(labels::Semantics semantics) {
  return semantics == labels::Semantics::kDefault ? "bevforge" : "roddick";
}

}  // namespace bev::pipeline
