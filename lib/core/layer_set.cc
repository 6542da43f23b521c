#include "core/layer_set.h"

#include <algorithm>

namespace bev {
namespace {

std::uint64_t LayersNaming(const std::vector<Layer>& layers, std::string_view name,
                           std::vector<std::string> LayerSources::*field) {
  std::uint64_t bits = 0;
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const std::vector<std::string>& names = layers[k].sources.*field;
    if (std::find(names.begin(), names.end(), name) != names.end()) bits |= std::uint64_t{1} << k;
  }
  return bits;
}

}  // namespace

bool CategoryMatches(std::string_view pattern, std::string_view category) {
  if (pattern == "*") return true;
  if (pattern.size() >= 2 && pattern.substr(pattern.size() - 2) == ".*") {
    // "vehicle.*" matches "vehicle.car", not "vehicles" nor "vehicle" itself.
    const std::string_view prefix = pattern.substr(0, pattern.size() - 1);
    return category.size() > prefix.size() && category.substr(0, prefix.size()) == prefix;
  }
  return pattern == category;
}

int LayerSet::IndexOf(std::string_view layer_name) const {
  for (int k = 0; k < num_layers(); ++k)
    if (layers[k].name == layer_name) return k;
  return -1;
}

std::vector<std::string> LayerSet::LayerNames() const {
  std::vector<std::string> names;
  for (const Layer& layer : layers) names.push_back(layer.name);
  return names;
}

std::uint64_t LayerSet::BoxLayers(std::string_view category) const {
  std::uint64_t bits = 0;
  for (std::size_t k = 0; k < layers.size(); ++k)
    for (const std::string& pattern : layers[k].sources.boxes)
      if (CategoryMatches(pattern, category)) {
        bits |= std::uint64_t{1} << k;
        break;
      }
  return bits;
}

std::uint64_t LayerSet::MapPolygonLayers(std::string_view layer) const {
  return LayersNaming(layers, layer, &LayerSources::map_polygons);
}

std::uint64_t LayerSet::RasterLayers(std::string_view layer) const {
  return LayersNaming(layers, layer, &LayerSources::rasters);
}

std::uint64_t LayerSet::MapLineLayers(std::string_view layer) const {
  return LayersNaming(layers, layer, &LayerSources::map_lines);
}

namespace {
std::vector<std::string> Sources(const std::vector<Layer>& layers,
                                 std::vector<std::string> LayerSources::*field) {
  std::vector<std::string> names;
  for (const Layer& layer : layers)
    for (const std::string& name : layer.sources.*field)
      if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
  return names;
}
}  // namespace

std::vector<std::string> LayerSet::MapPolygonSources() const {
  std::vector<std::string> names = Sources(layers, &LayerSources::map_polygons);
  for (const std::string& name : Sources(layers, &LayerSources::map_polygon_boundaries))
    if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
  return names;
}
std::vector<std::string> LayerSet::MapLineSources() const {
  return Sources(layers, &LayerSources::map_lines);
}

std::vector<std::string> LayerSet::RecordFilterFields() const {
  std::vector<std::string> names;
  for (const Layer& layer : layers)
    for (const RecordFilter& filter : layer.sources.where)
      if (std::find(names.begin(), names.end(), filter.field) == names.end()) names.push_back(filter.field);
  return names;
}

bool LayerSources::MatchesRecord(std::span<const RecordField> fields) const {
  for (const RecordFilter& filter : where) {
    const auto field = std::find_if(fields.begin(), fields.end(),
                                    [&](const RecordField& f) { return f.name == filter.field; });
    if (field == fields.end() ||
        std::find(filter.values.begin(), filter.values.end(), *field) == filter.values.end())
      return false;
  }
  return true;
}

}  // namespace bev
