#include <algorithm>
#include <iostream>

#include "pipeline/generate_argoverse.h"
#include "pipeline/generate_nuscenes.h"
#include "tools/subcommands.h"

namespace bev::tools {
namespace {

// Shared flags of `generate nuscenes` and `generate argoverse`.
struct CommonFlags {
  std::string out_dir;
  std::string list_file;
  std::string split_name;
  std::vector<std::string> cameras;
  int jobs = 0;
  std::string compat;
  std::string unmapped = "invalid";
  std::string visibility = "shadow";
  bool keep_going = false;
  bool quiet = false;
  std::string format = "png";
  std::size_t shard_samples = 1000;
  std::uint64_t shard_bytes = 1'000'000'000;
  bool embed_images = false;
  std::string partition = "0/1";
  // What to label: a preset, optionally changed.
  std::string preset = "pon";
  std::string view;
  std::string extent;
  double resolution_m = 0;
  std::string classes_file;
  std::string fov = "none";
  bool force_grid = false;
  double line_width_m = 0;
  bool vectors = false;
  int vector_points = 0;
};

void AddCommonFlags(CLI::App* sub, CommonFlags* flags, const std::string& unit) {
  sub->add_option("--out", flags->out_dir, "Output directory")->required();
  auto* scenes = sub->add_option("--" + unit + "s", flags->list_file,
                                 "File with one " + unit + " name a line to label");
  sub->add_option("--split", flags->split_name,
                  "A shipped split list (splits/<dataset>/<NAME>.txt), e.g. roddick-val")
      ->excludes(scenes);
  sub->add_option("--cameras", flags->cameras, "Cameras to label (default all)")->delimiter(',');
  sub->add_option("--jobs", flags->jobs, "Worker threads (0 = every core)")->check(CLI::NonNegativeNumber);
  sub->add_option("--compat", flags->compat,
                  "'roddick': reproduce the reference scripts pixel for pixel; 'bevfusion' (with "
                  "--preset bevfusion-map): BEVFusion's map targets bit for bit")
      ->check(CLI::IsMember({"roddick", "bevfusion"}));
  sub->add_option("--unmapped", flags->unmapped,
                  "Unmapped categories: 'invalid' (ignore cells, as the reference) or 'drop'")
      ->check(CLI::IsMember({"invalid", "drop"}));
  sub->add_option("--visibility", flags->visibility,
                  "LiDAR visibility rule (default semantics): 'shadow' (every return; obstacles "
                  "cast shadows) or 'ground-trace' (only ground returns are traced, the old rule)")
      ->check(CLI::IsMember({"shadow", "ground-trace"}))
      ->capture_default_str();
  sub->add_flag("--keep-going", flags->keep_going,
                "Record failed samples in failures.json and finish the rest");
  sub->add_flag("--quiet", flags->quiet, "No progress line");
  sub->add_option("--format", flags->format,
                  "png (label PNG layout), shards (WebDataset tars in <out>/shards/) or png,shards")
      ->capture_default_str();
  sub->add_option("--shard-samples", flags->shard_samples, "Camera images per shard at most")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--shard-bytes", flags->shard_bytes, "Bytes per shard at most (a lone bigger sample still fits)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_flag("--embed-images", flags->embed_images, "Put each camera JPEG into the shards as <key>.jpg");
  sub->add_option("--preset", flags->preset,
                  "pon: the paper's camera grid and classes; lss: ego-centred 100 m x 100 m at "
                  "0.5 m (Lift-Splat-Shoot / CVT layers); bevfusion-map, hdmapnet (nuScenes)")
      ->capture_default_str();
  sub->add_option("--view", flags->view, "camera | ego | lidar: the label's frame (overrides the preset)")
      ->check(CLI::IsMember({"camera", "ego", "lidar"}));
  sub->add_option("--extent", flags->extent,
                  "x_min,x_max,y_min,y_max in metres of the view (camera view: x = depth, y = camera x)");
  sub->add_option("--resolution", flags->resolution_m, "Cell size in metres")->check(CLI::PositiveNumber);
  sub->add_option("--classes", flags->classes_file,
                  "A layer set file (schemas/layer-set.schema.json) instead of the preset's");
  sub->add_option("--fov", flags->fov,
                  "ego/lidar views: 'cameras' marks cells outside every camera's horizontal field of "
                  "view INVALID; 'none' (default) keeps the LiDAR rule only")
      ->check(CLI::IsMember({"none", "cameras"}));
  sub->add_flag("--force-grid", flags->force_grid, "Allow a grid of more than 4096 x 4096 cells");
  sub->add_option("--line-width", flags->line_width_m,
                  "Width in metres of every line and boundary layer (default: the layer set's width_m)")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--vectors", flags->vectors,
                "Also write each label's map elements as polylines: <key>.vectors.json (ego/lidar views)");
  sub->add_option("--vector-points", flags->vector_points,
                  "With --vectors: resample each element to N equally spaced points")
      ->check(CLI::Range(2, 100000));
  sub->add_option("--partition", flags->partition,
                  "I/N: label only worker I's share of N (whole " + unit +
                      "s, round-robin over sorted names); merge with `bevforge merge`")
      ->capture_default_str();
}

void ApplyCommonFlags(const CommonFlags& flags, const std::string& dataset,
                      pipeline::LabelRunOptions* run) {
  pipeline::LabelSpecRequest request;
  request.preset = flags.preset;
  if (!flags.view.empty()) request.view = flags.view;
  if (!flags.extent.empty()) request.extent = flags.extent;
  if (flags.resolution_m > 0) request.resolution_m = flags.resolution_m;
  if (!flags.classes_file.empty()) request.classes_file = flags.classes_file;
  request.force_grid = flags.force_grid;
  if (flags.line_width_m > 0) request.line_width_m = flags.line_width_m;
  run->spec = pipeline::ResolveLabelSpec(request, dataset);
  run->fov_of_cameras = flags.fov == "cameras";
  run->vectors = flags.vectors;
  run->vector_options.points_per_element = flags.vector_points;
  run->out_dir = flags.out_dir;
  run->cameras = flags.cameras;
  run->parallel = {.jobs = flags.jobs, .keep_going = flags.keep_going};
  run->show_progress = !flags.quiet;
  run->semantics = flags.compat == "roddick"     ? labels::Semantics::kRoddick
                   : flags.compat == "bevfusion" ? labels::Semantics::kBevfusion
                                                 : labels::Semantics::kDefault;
  run->visibility = flags.visibility == "ground-trace" ? visibility::VisibilityRule::kGroundTrace
                                                      : visibility::VisibilityRule::kShadow;
  run->unmapped =
      flags.unmapped == "drop" ? labels::UnmappedPolicy::kDrop : labels::UnmappedPolicy::kInvalid;
  run->format = pipeline::ParseOutputFormat(flags.format);
  run->shards.limits = {.max_samples = flags.shard_samples, .max_bytes = flags.shard_bytes};
  run->shards.embed_images = flags.embed_images;
  run->shards.split = flags.split_name.empty() ? "all" : flags.split_name;
  run->shards.partition = pipeline::ParsePartition(flags.partition);
  if (!run->format.shards && (flags.embed_images || run->shards.partition.count > 1))
    throw std::invalid_argument("--embed-images and --partition need --format shards or png,shards");
}

}  // namespace

void RegisterGenerate(CLI::App& app, Action* action) {
  CLI::App* generate = app.add_subcommand("generate", "Write BEV labels for a dataset");
  generate->require_subcommand(1);

  // Flags outlive the parse: the action reads them after CLI11 returns.
  static CommonFlags nu_flags_storage;
  static pipeline::NuScenesGenerateOptions nu_storage;
  CommonFlags* nu_flags = &nu_flags_storage;
  pipeline::NuScenesGenerateOptions* nu = &nu_storage;
  CLI::App* nuscenes = generate->add_subcommand(
      "nuscenes", "One 16-bit label PNG per camera keyframe image: <out>/<sample_data token>.png");
  nuscenes->add_option("--dataroot", nu->dataroot, "nuScenes root (holds <version>/, samples/, maps/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  nuscenes->add_option("--version", nu->version, "Table version: v1.0-trainval, v1.0-mini, v1.0-test")
      ->capture_default_str();
  AddCommonFlags(nuscenes, nu_flags, "scene");
  nuscenes->add_option("--lidar-sweeps", nu->lidar_sweeps,
                       "Accumulate this many previous LiDAR sweeps for visibility (default semantics)")
      ->check(CLI::NonNegativeNumber);
  nuscenes->add_flag("--no-map", nu->without_map,
                     "Leave the map layers empty (dataroot without maps/expansion/)");
  nuscenes->add_option("--min-lidar-points", nu->run.min_lidar_points,
                       "Drop boxes with fewer LiDAR points (0 keeps all)")
      ->check(CLI::NonNegativeNumber);
  nuscenes->callback([=] {
    *action = [=] {
      ApplyCommonFlags(*nu_flags, "nuscenes", &nu->run);
      // Before anything is written: a mistyped channel must not label nothing.
      pipeline::CheckNuScenesCameras(nu->run.cameras);
      if (!nu_flags->list_file.empty()) nu->scene_list = pipeline::ReadSelectionList(nu_flags->list_file);
      if (!nu_flags->split_name.empty())
        nu->scene_list = pipeline::ReadSelectionList(pipeline::SplitFile("nuscenes", nu_flags->split_name));
      const pipeline::GenerateSummary summary = pipeline::GenerateNuScenes(*nu);
      std::cout << pipeline::FormatSummary(summary) << "labels in " << nu->run.out_dir.string() << "\n";
      std::cerr << pipeline::FailureReport(summary, nu_flags->keep_going);
      return pipeline::SummaryExitCode(summary, nu_flags->keep_going);
    };
  });

  static CommonFlags av_flags_storage;
  static pipeline::ArgoverseGenerateOptions av_storage;
  CommonFlags* av_flags = &av_flags_storage;
  pipeline::ArgoverseGenerateOptions* av = &av_storage;
  CLI::App* argoverse = generate->add_subcommand(
      "argoverse",
      "One label per LiDAR sweep and ring camera: <out>/<split>/<log>/<camera>/<camera>_<ts>.png");
  argoverse->add_option("--root", av->root, "Argoverse 1.1 tracking root (holds <split>/<log>/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  argoverse->add_option("--splits", av->splits, "Split folders to read")
      ->delimiter(',')
      ->capture_default_str();
  argoverse->add_option("--maps", av->map_dir, "map_files folder (default <root>/map_files)");
  AddCommonFlags(argoverse, av_flags, "log");
  argoverse->callback([=] {
    *action = [=] {
      ApplyCommonFlags(*av_flags, "argoverse", &av->run);
      if (!av_flags->list_file.empty()) av->log_list = pipeline::ReadSelectionList(av_flags->list_file);
      if (!av_flags->split_name.empty())
        av->log_list = pipeline::ReadSelectionList(pipeline::SplitFile("argoverse", av_flags->split_name));
      const pipeline::GenerateSummary summary = pipeline::GenerateArgoverse(*av);
      std::cout << pipeline::FormatSummary(summary) << "labels in " << av->run.out_dir.string() << "\n";
      std::cerr << pipeline::FailureReport(summary, av_flags->keep_going);
      return pipeline::SummaryExitCode(summary, av_flags->keep_going);
    };
  });
}

}  // namespace bev::tools
