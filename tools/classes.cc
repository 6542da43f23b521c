#include <iostream>

#include "pipeline/label_spec.h"
#include "tools/subcommands.h"

namespace bev::tools {

void RegisterClasses(CLI::App& app, Action* action) {
  CLI::App* sub = app.add_subcommand(
      "classes", "Print the shipped layer sets (layersets/*.json): each layer's bit and sources");
  static std::string file;
  sub->add_option("--classes", file, "Print this layer set file instead");
  sub->callback([action] {
    *action = [] {
      std::vector<LayerSet> sets;
      if (!file.empty()) {
        sets.push_back(pipeline::ReadLayerSetFile(file, ""));
      } else {
        for (const char* name : {"nuscenes-pon", "nuscenes-lss", "nuscenes-hdmapnet", "argoverse-pon"})
          sets.push_back(pipeline::ShippedLayerSet(name, ""));
      }
      const auto join = [](const std::vector<std::string>& names) {
        std::string out;
        for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
        return out;
      };
      for (const LayerSet& set : sets) {
        std::cout << set.name << (set.dataset.empty() ? "" : " (" + set.dataset + ")") << ":\n";
        for (int i = 0; i < set.num_layers(); ++i) {
          const LayerSources& s = set.layers[i].sources;
          std::cout << "  bit " << i << "  " << set.layers[i].name;
          if (!s.map_polygons.empty()) std::cout << "  map: " << join(s.map_polygons);
          if (!s.boxes.empty()) std::cout << "  boxes: " << join(s.boxes);
          if (!s.rasters.empty()) std::cout << "  raster: " << join(s.rasters);
          if (!s.map_lines.empty()) std::cout << "  lines: " << join(s.map_lines);
          if (!s.map_polygon_boundaries.empty())
            std::cout << "  boundary of: " << join(s.map_polygon_boundaries);
          if (s.draws_lines()) std::cout << "  (" << s.line_width_m << " m wide)";
          std::cout << '\n';
        }
        std::cout << "  bit " << set.invalid_bit() << "  INVALID\n";
      }
      return 0;
    };
  });
}

}  // namespace bev::tools
