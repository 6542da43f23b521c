#include "fusemap/fuse_run.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"
#include "fusemap/prediction_inputs.h"
#include "gdalio/gdal_io.h"
#include "records/label_reader.h"
#include "viewer/fused_map_figure.h"
#include "viewer/render.h"

namespace bev::fusemap {

namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

// One map to make: which labels (indices into the inputs, in time order).
struct MapPlan {
  std::string name;
  std::string location;
  std::vector<std::size_t> labels;
};

std::string Format(const char* fmt, double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, fmt, v);
  return buffer;
}

// The ego positions of the map's samples in time order, one per sample.
std::vector<std::pair<double, double>> Trajectory(const std::vector<LabelInput>& inputs,
                                                  const MapPlan& plan) {
  std::vector<std::pair<double, double>> points;
  std::set<std::string> seen;
  for (std::size_t i : plan.labels)
    if (seen.insert(inputs[i].sample_token).second) points.emplace_back(inputs[i].ego_x_m, inputs[i].ego_y_m);
  return points;
}

std::string TrajectoryText(const std::vector<std::pair<double, double>>& points) {
  std::string text;
  for (const auto& [x, y] : points) {
    if (!text.empty()) text += ';';
    text += Format("%.3f", x) + "," + Format("%.3f", y);
  }
  return text;
}

// Layer indices (bits) to fuse, in labels.json order unless named.
std::vector<int> SelectLayers(const records::LabelSetSpec& spec, const std::vector<std::string>& names) {
  std::vector<int> bits;
  if (names.empty()) {
    for (int b = 0; b < spec.num_layers(); ++b) bits.push_back(b);
    return bits;
  }
  for (const std::string& name : names) {
    const auto it = std::find(spec.layer_names.begin(), spec.layer_names.end(), name);
    if (it == spec.layer_names.end()) {
      std::string known;
      for (const std::string& n : spec.layer_names) known += " " + n;
      throw std::invalid_argument("--layers: no layer '" + name + "' in labels.json (layers:" + known + ")");
    }
    bits.push_back(static_cast<int>(it - spec.layer_names.begin()));
  }
  return bits;
}

void SweepTempFiles(const fs::path& dir) {
  if (!fs::is_directory(dir)) return;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir))
    if (entry.is_regular_file() && IsAtomicTempName(entry.path())) {
      std::error_code ignored;
      fs::remove(entry.path(), ignored);
    }
}

}  // namespace

std::vector<std::uint8_t> FusedMapFigurePng(const FusedMap& fused, const std::string& title) {
  viewer::FusedMapPicture picture;
  picture.width = fused.grid.width;
  picture.height = fused.grid.height;
  picture.resolution_m = fused.grid.resolution_m;
  picture.layer_names = fused.layer_names;
  picture.layer_bits = fused.layer_bits;
  for (const auto& plane : fused.probability) picture.probability.push_back(plane.data());
  picture.count = fused.count.data();
  std::stringstream points(fused.Metadata("BEVFORGE_EGO_TRAJECTORY"));
  for (std::string point; std::getline(points, point, ';');) {
    double x = 0, y = 0;
    if (std::sscanf(point.c_str(), "%lf,%lf", &x, &y) != 2) continue;
    picture.trajectory_px.emplace_back((x - fused.grid.x_min_m) / fused.grid.resolution_m,
                                       (fused.grid.y_max_m - y) / fused.grid.resolution_m);
  }
  picture.title = title;
  return viewer::EncodeFigurePng(viewer::RenderFusedMapFigure(picture));
}

std::vector<FusedMapReport> RunFuse(const FuseOptions& options) {
  fuse::CheckFusionParams(options.params);
  if (!(options.resolution_m > 0)) throw std::invalid_argument("--resolution must be > 0");
  // GDAL writes every map: a missing module is reported before any label is read.
  gdalio::LoadGdal();
  const fs::path labels_json = options.labels_dir / "labels.json";
  const records::LabelSetSpec spec = records::ReadLabelSetSpec(labels_json);
  const std::vector<int> layer_bits = SelectLayers(spec, options.layers);
  std::vector<std::string> layer_names;
  for (int b : layer_bits) layer_names.push_back(spec.layer_names[b]);
  const int layers = static_cast<int>(layer_bits.size());

  std::vector<LabelInput> inputs = ReadLabelInputs(options.labels_dir, spec, options.selection);
  if (inputs.empty())
    throw InputError(labels_json, "no labels match the selection (--scene / --scenes / --location)");
  std::optional<PredictionReader> predictions;
  if (!options.pred_dir.empty()) predictions.emplace(options.pred_dir, spec);

  // Which maps: one of everything at --location, else one per scene / log.
  std::vector<MapPlan> plans;
  if (!options.selection.location.empty()) {
    plans.push_back({options.selection.location, options.selection.location, {}});
    for (std::size_t i = 0; i < inputs.size(); ++i) plans[0].labels.push_back(i);
  } else {
    std::map<std::string, std::size_t> by_group;
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      auto [it, fresh] = by_group.try_emplace(inputs[i].group, plans.size());
      if (fresh) plans.push_back({inputs[i].group, inputs[i].location, {}});
      plans[it->second].labels.push_back(i);
    }
    std::sort(plans.begin(), plans.end(), [](const MapPlan& a, const MapPlan& b) { return a.name < b.name; });
  }
  for (const MapPlan& plan : plans) {
    if (!IsPlainFileName(plan.name))
      throw InputError(labels_json, plan.name, "group", "not usable as a file name");
    if (plan.location.empty())
      throw InputError(fs::path(inputs[plan.labels[0]].source), inputs[plan.labels[0]].key + ".json", "location",
                       "camera labels (bevforge-sample-v1) do not record where they are: give --location");
  }

  fs::create_directories(options.out_dir);
  SweepTempFiles(options.out_dir);
  std::vector<FusedMapReport> reports;
  ojson maps_json = ojson::array();
  std::vector<std::uint64_t> cells;
  for (const MapPlan& plan : plans) {
    const auto start = std::chrono::steady_clock::now();
    FusedMapReport report;
    report.name = plan.name;
    report.tif = options.out_dir / (plan.name + ".tif");
    report.preview = options.out_dir / (plan.name + ".png");
    report.labels = plan.labels.size();
    report.crs = CrsFor(spec.dataset, plan.location);
    std::vector<fuse::LabelFootprint> footprints;
    for (std::size_t i : plan.labels) footprints.push_back(inputs[i].footprint);
    report.grid = fuse::GridCovering(footprints, options.resolution_m);
    const auto trajectory = Trajectory(inputs, plan);
    report.samples = trajectory.size();

    CogSpec cog;
    cog.grid = report.grid;
    cog.crs_wkt = report.crs.wkt;
    cog.layer_names = layer_names;
    cog.layer_bits = layer_bits;
    cog.band_type = options.band_type;
    cog.compression = options.compression;
    cog.metadata = {
        {"BEVFORGE_MAP", plan.name},
        {"BEVFORGE_DATASET", spec.dataset},
        {"BEVFORGE_LOCATION", plan.location},
        {"BEVFORGE_CRS", report.crs.name},
        {"BEVFORGE_CRS_PROJ", report.crs.proj},
        {"BEVFORGE_LAYERS", [&] {
           std::string s;
           for (const std::string& n : layer_names) s += (s.empty() ? "" : ",") + n;
           return s;
         }()},
        {"BEVFORGE_PRIOR", Format("%.17g", options.params.prior)},
        {"BEVFORGE_HIT", Format("%.17g", options.params.hit)},
        {"BEVFORGE_MISS", Format("%.17g", options.params.miss)},
        {"BEVFORGE_LOG_ODDS_CLAMP", Format("%.17g", options.params.clamp)},
        {"BEVFORGE_LABELS", std::to_string(plan.labels.size())},
        {"BEVFORGE_SOURCE", options.pred_dir.empty() ? "labels" : "predictions"},
        {"BEVFORGE_EGO_TRAJECTORY", TrajectoryText(trajectory)},
    };
    CogWriter writer(report.tif, cog);

    // Progress counts label-block visits: a label decoded for each block it touches.
    std::uint64_t visits = 0;
    {
      const int b = options.block_cells;
      for (const fuse::LabelFootprint& f : footprints) {
        const fuse::Bounds bounds = fuse::FootprintBounds(f);
        const auto cell_of = [&](double v) { return static_cast<long>(std::floor(v / options.resolution_m / b)); };
        visits += static_cast<std::uint64_t>((cell_of(bounds.x_max - report.grid.x_min_m) - cell_of(bounds.x_min - report.grid.x_min_m) + 1) *
                                             (cell_of(report.grid.y_max_m - bounds.y_min) - cell_of(report.grid.y_max_m - bounds.y_max) + 1));
      }
    }
    if (options.progress_start) options.progress_start(visits, "fuse " + plan.name);
    std::vector<float> scores;
    std::vector<std::uint8_t> valid;
    const auto evidence_of = [&](std::size_t k, fuse::LabelEvidence* evidence) {
      const LabelInput& in = inputs[plan.labels[k]];
      records::DecodeLabel(in.label_bytes, spec, in.source + ":" + in.key, &cells);
      if (predictions) {
        predictions->Scores(in.key, layer_bits, &scores);
        valid.resize(cells.size());
        for (std::size_t c = 0; c < cells.size(); ++c) valid[c] = ((cells[c] >> spec.invalid_bit) & 1) ? 0 : 1;
        fuse::ProbabilityEvidence(scores, valid, layers, options.params, evidence);
      } else {
        fuse::BinaryEvidence(cells, layer_bits, spec.invalid_bit, options.params, evidence);
      }
      if (options.progress_advance) options.progress_advance(1);
    };
    fuse::FuseInBlocks(report.grid, footprints, layers, options.params, options.block_cells, evidence_of,
                       [&](const fuse::LogOddsBlock& block) {
                         for (int r = 0; r < block.rows(); ++r)
                           for (int c = 0; c < block.cols(); ++c) report.observed_cells += block.count(r, c) > 0;
                         writer.WriteBlock(block);
                       });
    writer.Finish();
    if (options.progress_finish) options.progress_finish();

    // The preview is drawn from the written file (its overviews for a big map).
    WriteFileAtomic(report.preview,
                    FusedMapFigurePng(ReadFusedMap(report.tif, options.preview_max_px),
                                      plan.name + "  [" + spec.dataset + " " + plan.location + ", " +
                                          std::to_string(report.labels) + " labels fused, " +
                                          Format("%g", options.resolution_m) + " m]"));
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    ojson crs = {{"name", report.crs.name}, {"proj", report.crs.proj}, {"wkt", report.crs.wkt}};
    if (report.crs.geodetic)
      crs["origin"] = {{"lat_deg", report.crs.origin_lat_deg}, {"lon_deg", report.crs.origin_lon_deg}};
    ojson scenes = ojson::array();
    std::set<std::string> scene_set;
    for (std::size_t i : plan.labels) scene_set.insert(inputs[i].group);
    for (const std::string& s : scene_set) scenes.push_back(s);
    ojson bands = ojson::array();
    for (int k = 0; k < layers; ++k) bands.push_back({{"band", k + 1}, {"layer", layer_names[k]}, {"bit", layer_bits[k]}});
    bands.push_back({{"band", layers + 1}, {"layer", "observations"}});
    ojson points = ojson::array();
    for (const auto& [x, y] : trajectory) points.push_back({x, y});
    const fuse::MapGrid& g = report.grid;
    maps_json.push_back({{"name", plan.name},
                         {"file", report.tif.filename().string()},
                         {"preview", report.preview.filename().string()},
                         {"location", plan.location},
                         {"scenes", scenes},
                         {"labels", report.labels},
                         {"samples", report.samples},
                         {"extent", {{"x_min_m", g.x_min_m}, {"x_max_m", g.x_max_m()},
                                     {"y_min_m", g.y_min_m()}, {"y_max_m", g.y_max_m}}},
                         {"width", g.width},
                         {"height", g.height},
                         {"observed_cells", report.observed_cells},
                         {"crs", crs},
                         {"bands", bands},
                         {"ego_trajectory", points}});
    reports.push_back(std::move(report));
  }

  ojson doc;
  doc["format"] = "bevforge-fuse-v1";
  doc["inputs"] = {{"labels", options.labels_dir.string()},
                   {"labels_format", spec.format_version == 1 ? "bevforge-labels-v1" : "bevforge-labels-v2"},
                   {"dataset", spec.dataset},
                   {"frame", spec.frame},
                   {"predictions", options.pred_dir.empty() ? ojson(nullptr) : ojson(options.pred_dir.string())},
                   {"scene", options.selection.scene},
                   {"scenes", options.selection.scenes},
                   {"location", options.selection.location}};
  doc["fusion"] = {{"rule", "log-odds: l = l0 + sum(logit(p) - l0), clamped to [-c, c] after every update; "
                            "INVALID cells are no observation; labels in time order"},
                   {"prior", options.params.prior},
                   {"hit", options.params.hit},
                   {"miss", options.params.miss},
                   {"log_odds_clamp", options.params.clamp},
                   {"layers", layer_names}};
  doc["resolution_m"] = options.resolution_m;
  doc["band_type"] = options.band_type == BandType::kFloat32 ? "float32" : "uint8";
  doc["compression"] = options.compression == Compression::kZstd ? "zstd" : "deflate";
  doc["gdal_version"] = GdalVersion();
  doc["maps"] = maps_json;
  WriteFileAtomic(options.out_dir / "fuse.json", doc.dump(2) + "\n");
  return reports;
}

}  // namespace bev::fusemap
