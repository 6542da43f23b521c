#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/grid.h"
#include "labels/label_view.h"
#include "labels/map_vectors.h"
#include "pipeline/label_spec.h"
#include "pipeline/output_dir.h"
#include "pipeline/parallel.h"
#include "pipeline/shard_output.h"

namespace bev::pipeline {

// Options every generator shares.
struct LabelRunOptions {
  std::filesystem::path out_dir;
  std::vector<std::string> cameras;  // empty = every camera of the dataset
  LabelSpec spec;                    // the view and the layer set
  bool fov_of_cameras = false;       // ego/lidar views: `--fov cameras`
  labels::Semantics semantics = labels::Semantics::kDefault;
  labels::UnmappedPolicy unmapped = labels::UnmappedPolicy::kInvalid;
  int min_lidar_points = 0;
  // Default semantics: which LiDAR visibility rule (--visibility).
  visibility::VisibilityRule visibility = visibility::VisibilityRule::kShadow;
  ParallelOptions parallel;
  bool show_progress = true;
  // --vectors: each label's map elements as polylines, <key>.vectors.json
  // beside it and a vectors.json member in the shards (ego/lidar views).
  bool vectors = false;
  labels::VectorOptions vector_options;  // --vector-points
  OutputFormat format;   // PNG layout and/or tar shards
  ShardOptions shards;   // used when format.shards
};

// What a run did. Label counts are per camera image.
struct GenerateSummary {
  std::size_t items = 0;                 // samples (nuScenes) / sweeps (Argoverse)
  std::size_t labels_written = 0;
  std::size_t labels_already_done = 0;   // verified complete from an earlier run, skipped
  std::size_t items_failed = 0;
  std::size_t images_missing = 0;        // Argoverse: no camera image within the time limit
  bool interrupted = false;
  labels::LabelStats stats;              // over the labels written now
  int map_polygons_invalid = 0;          // in the loaded maps (skipped, as the references do)
  double load_seconds = 0;
  double label_seconds = 0;
  PackReport shards;                     // when shards were written
  std::vector<FailedItem> failures;
};

// A camera image to embed in the shards: member <key>.<member>, the file
// relative to the dataset root.
struct EmbeddedImage {
  std::string member;  // "jpg" (camera views), "CAM_FRONT.jpg" (ego views)
  std::string path;
};

// One label (a camera image's, or a sample's for ego/lidar views): where it
// goes and what it holds.
struct LabelOutput {
  std::filesystem::path path;
  std::vector<std::uint8_t> encoded;  // the label file's bytes (PNG or .npy)
  std::string key;                    // scene::Camera::key / the sample's key
  std::string metadata_json;          // <key>.json of the shards (when format.shards)
  std::string vectors_json;           // <key>.vectors.json (options.vectors), else empty
  std::vector<EmbeddedImage> images;  // --embed-images
};

// How a generator describes its work items to RunLabelJobs.
struct LabelJobs {
  std::size_t count = 0;
  std::string what;  // progress line title
  // The PNG-layout files of item i, known without loading its data, so a
  // resumed run can verify and skip finished items cheaply.
  std::function<std::vector<std::filesystem::path>(std::size_t)> outputs;
  // Builds the labels of item i (paths must equal outputs(i)); adds to *stats.
  std::function<std::vector<LabelOutput>(std::size_t, labels::LabelStats*)> build;
  // The sample keys of item i, in camera order (as outputs(i)): what the
  // shards will hold, known before any labelling.
  std::function<std::vector<std::string>(std::size_t)> keys;
  // Names item i in failures.json.
  std::function<std::string(std::size_t)> name;
  // For the shards: item i's group (scene / log) index in the unpartitioned
  // order, the manifest's header and groups, and the root that camera image
  // paths are relative to (--embed-images).
  std::function<std::size_t(std::size_t)> group;
  records::ShardManifest shard_manifest;
  std::filesystem::path dataset_root;
};

// Runs the jobs in parallel: verify-and-skip finished items, build, write each
// label atomically (format.png) and stream the samples into the shards
// (format.shards, see ShardStream), count, show progress, write
// failures.json. Fills *summary; the shards' index and manifest are written
// unless a signal stopped the run.
void RunLabelJobs(const LabelJobs& jobs, const LabelRunOptions& options, GenerateSummary* summary);

// The human-readable closing report.
std::string FormatSummary(const GenerateSummary& summary);

// The exit code a tool returns: 0 ok, 130 interrupted; when items failed, 3
// with --keep-going, else the first failure's: 2 bad input, 1 internal/I/O.
int SummaryExitCode(const GenerateSummary& summary, bool keep_going);
// What goes to stderr about failed items (empty when none): the first
// failure's message (file, record, field), and with --keep-going the count.
std::string FailureReport(const GenerateSummary& summary, bool keep_going);

// Label context fields that come straight from the shared options.
labels::LabelContext BaseLabelContext(const LabelRunOptions& options);

// Refuses option combinations no protocol defines (std::invalid_argument):
// --compat roddick outside the camera view, --fov cameras on a camera view,
// --vectors on a camera view, --vector-points without --vectors or below 2.
void CheckRunOptions(const LabelRunOptions& options);

// labels.json's description of the run's labels: v1 for the paper's label,
// v2 (view, layers with sources, encoding) otherwise. `layout_stem` is the
// label path without its extension ("<out>/<sample token>").
records::LabelSetDescription DescribeLabels(const LabelRunOptions& options,
                                            const std::string& dataset,
                                            const std::string& dataset_version,
                                            const std::vector<std::string>& cameras,
                                            const std::string& layout_stem);

// What every sample's <key>.json shares, from the description.
SampleRecordContext RecordContext(const records::LabelSetDescription& description,
                                  const std::string& timestamp_unit);

// The labels of one sample in the run's view: one per camera for camera
// views (key = the camera's key), one for ego/lidar views (key = sample_key);
// encoded as the run's encoding, paths from `path_of(key, camera or nullptr)`,
// and, when shards are written, the <key>.json of each (v1 per camera, v2 for
// the ground view, from `records`).
std::vector<LabelOutput> LabelSampleOutputs(
    const scene::Sample& sample, const std::string& sample_key, const LabelRunOptions& options,
    const labels::LabelContext& context, labels::LabelStats* stats,
    const std::function<std::filesystem::path(const std::string&, const scene::Camera*)>& path_of,
    const SampleRecordContext& records);

// "visibility=shadow" | "visibility=ground-trace" for labels.json's options
// (default semantics only: compat output records nothing new).
std::string VisibilityOption(visibility::VisibilityRule rule);

// Adds to description->options every option that shapes what lands in OUT
// besides the labels' meaning: the selection (`group_kind`=count and the md5
// of the sorted group names, before partitioning), the format and, with
// shards, their limits, embedded images, split name and partition count. With
// them in labels.json, PrepareOutputDir refuses a rerun with other ones
// before anything is deleted. Throws InputError when OUT's shard manifest
// belongs to another partition index (the index is not in labels.json:
// merge needs the partitions' labels.json to be equal).
void DescribeOutputShape(const LabelRunOptions& run, const std::vector<std::string>& group_names,
                         const std::string& group_kind, records::LabelSetDescription* description);

// "bevforge" | "roddick" | "bevfusion", as written in labels.json.
std::string SemanticsName(labels::Semantics semantics);

}  // namespace bev::pipeline
