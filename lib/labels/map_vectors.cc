#include "labels/map_vectors.h"

#include <algorithm>


namespace bev::labels {
namespace {

// The plane rectangle as a world quad, vertices in Shapely box() order.
geom::Quad WorldQuad(const geom::Rect& r, const geom::Affine2& world_from_plane) {
  return {world_from_plane(geom::Point2(r.x_max, r.y_min)), world_from_plane(geom::Point2(r.x_max, r.y_max)),
          world_from_plane(geom::Point2(r.x_min, r.y_max)), world_from_plane(geom::Point2(r.x_min, r.y_min))};
}

// How far beyond the window polygons are kept for the union: any positive
// margin keeps the cut edges out of the window; a metre is far from rounding.
constexpr double kUnionMarginM = 1.0;

void AddLines(const MapIndex& map, const LayerSources& layer_sources, const std::vector<std::string>& sources, int layer,
              const geom::Affine2& plane_from_world, const geom::Quad& world_window,
              const geom::Rect& window, std::vector<MapElement>* out) {
  std::vector<geom::Point2> plane;
  for (const std::string& source : sources)
    for (const scene::MapLine* line : map.LinesNear(source, world_window)) {
      if (!layer_sources.MatchesRecord(line->fields)) continue;
      plane.clear();
      for (const geom::Point2& p : line->world) plane.push_back(plane_from_world(p));
      for (geom::Polyline2& part : geom::ClipPolylineToRect(plane, false, window)) {
        MapElement element{layer, std::move(part), {}};
        if (!line->token.empty()) element.tokens.push_back(line->token);
        out->push_back(std::move(element));
      }
    }
}

void AddOutlines(const MapIndex& map, const LayerSources& layer_sources, const std::vector<std::string>& sources, int layer,
                 const geom::Affine2& world_from_plane, const geom::Affine2& plane_from_world,
                 const geom::Rect& window, std::vector<MapElement>* out) {
  const geom::Quad grown = WorldQuad(window.Grown(kUnionMarginM), world_from_plane);
  const geom::PolygonIndex& index = map.polygons();
  std::vector<geom::Polygon2> pieces;  // in the plane
  std::vector<const std::string*> piece_token;
  for (const std::string& source : sources) {
    const int group = map.LayerGroup(source);
    if (group < 0) continue;
    for (int id : index.Query(group, grown).ids) {
      if (!layer_sources.MatchesRecord(map.polygon_fields(id))) continue;
      for (const geom::Polygon2& part : index.ClipToQuad(id, grown)) {
        geom::Polygon2 plane;
        for (const geom::Point2& p : part.exterior) plane.exterior.push_back(plane_from_world(p));
        for (const geom::Ring& hole : part.holes) {
          plane.holes.emplace_back();
          for (const geom::Point2& p : hole) plane.holes.back().push_back(plane_from_world(p));
        }
        pieces.push_back(std::move(plane));
        piece_token.push_back(&map.polygon_token(id));
      }
    }
  }
  for (const geom::UnionOutline& outline : geom::UnionOutlines(pieces)) {
    std::vector<std::string> tokens;
    for (int member : outline.members)
      if (!piece_token[member]->empty()) tokens.push_back(*piece_token[member]);
    std::sort(tokens.begin(), tokens.end());
    tokens.erase(std::unique(tokens.begin(), tokens.end()), tokens.end());
    for (const geom::Ring& ring : outline.rings)
      for (geom::Polyline2& part : geom::ClipPolylineToRect(ring, true, window))
        out->push_back({layer, std::move(part), tokens});
  }
}

}  // namespace

std::vector<MapElement> LayerElementsInWindow(const MapIndex& map, const LayerSources& sources, int layer,
                                              const geom::View& view, const geom::Rect& window,
                                              const ElementSources& which) {
  const geom::Affine2& world_from_plane = view.world_from_plane;
  const geom::Affine2 plane_from_world = world_from_plane.Inverse();
  std::vector<MapElement> out;
  if (which.lines && !sources.map_lines.empty())
    AddLines(map, sources, sources.map_lines, layer, plane_from_world, WorldQuad(window, world_from_plane), window,
             &out);
  std::vector<std::string> outlined;
  if (which.boundaries) outlined = sources.map_polygon_boundaries;
  if (which.polygons)
    for (const std::string& name : sources.map_polygons)
      if (std::find(outlined.begin(), outlined.end(), name) == outlined.end()) outlined.push_back(name);
  if (!outlined.empty()) AddOutlines(map, sources, outlined, layer, world_from_plane, plane_from_world, window, &out);
  return out;
}

std::vector<MapElement> MapVectorsInView(const MapIndex& map, const LayerSet& layers,
                                         const geom::View& view, const VectorOptions& options) {
  const GridSpec& g = view.grid;
  const geom::Rect window{g.x_min_m, g.z_min_m, g.x_max_m(), g.z_max_m()};
  std::vector<MapElement> out;
  for (int k = 0; k < layers.num_layers(); ++k) {
    for (MapElement& element : LayerElementsInWindow(map, layers.layers[k].sources, k, view, window,
                                                           {.lines = true, .boundaries = true, .polygons = true})) {
      // Plane (x, z) -> the view's (x, y) = (z, x): rows are the view's x.
      for (geom::Point2& p : element.line.points) p = geom::Point2(p.y(), p.x());
      if (options.points_per_element >= 2) {
        element.line.points = geom::ResamplePolyline(element.line, options.points_per_element);
      } else if (element.line.closed) {
        element.line.points.push_back(element.line.points.front());
      }
      out.push_back(std::move(element));
    }
  }
  return out;
}

}  // namespace bev::labels
