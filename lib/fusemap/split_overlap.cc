#include "fusemap/split_overlap.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"
#include "fusemap/cog_writer.h"
#include "viewer/fused_map_figure.h"
#include "viewer/render.h"

namespace bev::fusemap {

namespace {

namespace fs = std::filesystem;

constexpr int kMaxCanvasPx = 2048;

struct SceneMap {
  fs::path file;
  bool train = false;
};

}  // namespace

std::vector<LocationOverlap> DrawSplitOverlap(const fs::path& map_dir, const std::set<std::string>& train,
                                              const std::set<std::string>& val) {
  const fs::path fuse_json = map_dir / "fuse.json";
  const nlohmann::json doc = nlohmann::json::parse(ReadFileText(fuse_json), nullptr, false);
  if (!doc.is_object() || !doc.contains("maps") || !doc["maps"].is_array())
    throw InputError(fuse_json, "", "maps", "not a bevforge fuse.json");
  std::map<std::string, std::vector<SceneMap>> by_location;
  for (std::size_t i = 0; i < doc["maps"].size(); ++i) {
    const nlohmann::json& m = doc["maps"][i];
    if (!m.is_object() || !m.value("file", nlohmann::json()).is_string() ||
        !m.value("location", nlohmann::json()).is_string() || !m.value("scenes", nlohmann::json()).is_array())
      throw InputError(fuse_json, i, "maps", "a map without file, location and scenes");
    bool all_train = true, all_val = true;
    for (const nlohmann::json& s : m["scenes"]) {
      const std::string name = s.is_string() ? s.get<std::string>() : "";
      all_train = all_train && train.count(name);
      all_val = all_val && val.count(name);
    }
    if (m["scenes"].empty() || (!all_train && !all_val)) continue;
    const std::string file = m["file"].get<std::string>();
    if (!IsPlainFileName(file)) throw InputError(fuse_json, i, "file", "not a file name in MAPDIR");
    by_location[m["location"].get<std::string>()].push_back({map_dir / file, all_train});
  }

  std::vector<LocationOverlap> out;
  for (const auto& [location, maps] : by_location) {
    LocationOverlap result;
    result.location = location;
    std::vector<FusedMap> read;
    for (const SceneMap& m : maps) {
      read.push_back(ReadFusedMap(m.file));
      (m.train ? result.train_maps : result.val_maps)++;
    }
    if (result.train_maps == 0 || result.val_maps == 0) continue;
    // The union of the maps' extents on their shared lattice.
    const double res = read[0].grid.resolution_m;
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (std::size_t k = 0; k < read.size(); ++k) {
      const auto& g = read[k].grid;
      if (std::abs(g.resolution_m - res) > 1e-9 * res)
        throw InputError(maps[k].file, "", "resolution", "differs from the other maps of " + location);
      x0 = std::min(x0, g.x_min_m);
      x1 = std::max(x1, g.x_max_m());
      y0 = std::min(y0, g.y_min_m());
      y1 = std::max(y1, g.y_max_m);
    }
    const int width = static_cast<int>(std::lround((x1 - x0) / res));
    const int height = static_cast<int>(std::lround((y1 - y0) / res));
    // The picture at most kMaxCanvasPx a side: k x k map cells a pixel.
    const int k = std::max(1, (std::max(width, height) + kMaxCanvasPx - 1) / kMaxCanvasPx);
    const int cw = (width + k - 1) / k, ch = (height + k - 1) / k;
    std::vector<std::uint8_t> seen(static_cast<std::size_t>(cw) * ch, 0);  // bit 0 train, bit 1 val
    std::vector<std::uint8_t> cell_seen(static_cast<std::size_t>(width) * height, 0);
    for (std::size_t m = 0; m < read.size(); ++m) {
      const FusedMap& f = read[m];
      const int dc = static_cast<int>(std::lround((f.grid.x_min_m - x0) / res));
      const int dr = static_cast<int>(std::lround((y1 - f.grid.y_max_m) / res));
      const std::uint8_t bit = maps[m].train ? 1 : 2;
      for (int r = 0; r < f.grid.height; ++r)
        for (int c = 0; c < f.grid.width; ++c)
          if (f.count[static_cast<std::size_t>(r) * f.grid.width + c] > 0) {
            cell_seen[static_cast<std::size_t>(r + dr) * width + c + dc] |= bit;
            seen[static_cast<std::size_t>((r + dr) / k) * cw + (c + dc) / k] |= bit;
          }
    }
    const double cell_m2 = res * res;
    for (std::uint8_t s : cell_seen) {
      result.train_m2 += (s & 1) ? cell_m2 : 0;
      result.val_m2 += (s & 2) ? cell_m2 : 0;
      result.both_m2 += s == 3 ? cell_m2 : 0;
    }
    viewer::OverlapPicture picture;
    picture.width = cw;
    picture.height = ch;
    picture.resolution_m = res * k;
    picture.cells = std::move(seen);
    char title[256];
    std::snprintf(title, sizeof title, "%s: %zu train / %zu val maps; val observed %.0f m2, %.0f m2 (%.1f%%) also in train",
                  location.c_str(), result.train_maps, result.val_maps, result.val_m2, result.both_m2,
                  result.val_m2 > 0 ? 100 * result.both_m2 / result.val_m2 : 0.0);
    picture.title = title;
    result.figure_png = viewer::EncodeFigurePng(viewer::RenderOverlapFigure(picture));
    out.push_back(std::move(result));
  }
  return out;
}

}  // namespace bev::fusemap
