#include "records/map_vectors_json.h"

#include <cmath>

#include <nlohmann/json.hpp>

namespace bev::records {
namespace {

using ojson = nlohmann::ordered_json;

double Micrometres(double v) {
  const double rounded = std::round(v * 1e6) / 1e6;
  return rounded == 0 ? 0.0 : rounded;  // no "-0.0"
}

}  // namespace

std::string MapVectorsJson(const std::string& key, const VectorsHeader& header,
                           const std::vector<VectorElement>& elements) {
  ojson j;
  j["format"] = "bevforge-vectors-v1";
  j["key"] = key;
  j["frame"] = std::string(geom::ViewFrameName(header.frame));
  j["x_min_m"] = header.x_min_m;
  j["x_max_m"] = header.x_max_m;
  j["y_min_m"] = header.y_min_m;
  j["y_max_m"] = header.y_max_m;
  j["axes"] = header.frame == geom::ViewFrame::kCamera
                  ? "[x, y]: x = camera z (forward), y = camera x (right), metres"
                  : "[x, y] of the view's frame, metres (the label's [i, j] axes)";
  j["classes"] = header.classes;
  if (header.points_per_element >= 2) {
    j["points_per_element"] = header.points_per_element;
  } else {
    j["points_per_element"] = nullptr;
  }
  ojson list = ojson::array();
  for (const VectorElement& e : elements) {
    ojson points = ojson::array();
    for (const geom::Point2& p : e.points) points.push_back({Micrometres(p.x()), Micrometres(p.y())});
    list.push_back({{"class", e.class_name},
                    {"class_index", e.class_index},
                    {"closed", e.closed},
                    {"points", std::move(points)},
                    {"tokens", e.tokens}});
  }
  j["elements"] = std::move(list);
  return j.dump() + "\n";
}

std::filesystem::path VectorsPathOf(const std::filesystem::path& label_path) {
  std::filesystem::path path = label_path;
  path.replace_extension(".vectors.json");
  return path;
}

}  // namespace bev::records
