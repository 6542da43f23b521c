#include "dataset/nuscenes/map_expansion.h"

#include <geos_c.h>
#include <simdjson.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <deque>
#include <optional>
#include <string_view>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::dataset::nuscenes {
namespace {

namespace od = simdjson::ondemand;

// The polygon layers in the order their polygons are returned: the paper's
// four (drivable_area by polygon_tokens, the rest by polygon_token), then
// those read only on request. Then the line layers (line_token), on request.
constexpr std::array<const char*, 8> kPolygonLayers = {"drivable_area", "ped_crossing", "walkway", "carpark_area",
                                                       "road_segment",  "road_block",   "lane",    "stop_line"};
constexpr std::size_t kNumPaperLayers = 4;
constexpr std::array<const char*, 2> kLineLayers = {"road_divider", "lane_divider"};
using geom::Point2;
using geom::Polygon2;
using geom::Ring;

// Where the parser is, for error messages: "<layer> <i>" and a field. Both
// are spelled out only for an error: they change at every record and field.
struct Cursor {
  const std::filesystem::path* file;
  const char* layer = nullptr;  // the record's layer; nullptr: no record
  std::size_t index = 0;
  std::string_view field;       // a literal, or a name of the request

  std::string record() const { return layer == nullptr ? "" : std::string(layer) + " " + std::to_string(index); }
  [[noreturn]] void Fail(const std::string& problem) const {
    throw InputError(*file, record(), std::string(field), problem);
  }
};

std::string_view RequireString(od::value value, const Cursor& at) {
  std::string_view text;
  if (value.get_string().get(text)) at.Fail("expected a string");
  return text;
}

double RequireDouble(od::value value, const Cursor& at) {
  double number = 0;
  if (value.get_double().get(number)) at.Fail("expected a number");
  return number;
}

// The file is read in one pass, each object's fields in the order they come
// (as the tables are), never by name: simdjson 3.0's on-demand
// find_field_unordered assumes that what it passed over is well formed when
// it wraps around, and malformed JSON met again there is undefined behaviour
// (a fuzz finding, fuzz/README.md). Read in order, nothing is met twice, and
// the file needs no whole-document DOM parse to validate it first (a tape
// about twice the file's size: 2-3 % of a bench run).

// Calls fn(object, index) for each element of the layer array `value`.
template <typename F>
void ForEachRecordOf(od::value value, const char* layer, Cursor* at, F fn) {
  at->layer = nullptr;
  at->field = layer;
  od::array array;
  if (value.get_array().get(array)) at->Fail("expected an array of records");
  std::size_t index = 0;
  for (od::value element : array) {
    at->layer = layer;
    at->index = index;
    at->field = {};
    od::object object;
    if (element.get_object().get(object)) at->Fail("record is not an object");
    fn(object, index);
    ++index;
  }
  at->layer = nullptr;
}

// Calls fn(k, value) for each field of `object` named keys[k], in file
// order, the first of a repeated key only (as a lookup by name would find);
// returns the keys seen, bit k for keys[k].
template <std::size_t N, typename F>
std::uint32_t ForEachField(od::object& object, const std::array<std::string_view, N>& keys, F fn) {
  std::uint32_t seen = 0;
  static_assert(N <= 32);
  for (od::field field : object) {
    const std::string_view key = field.unescaped_key();
    for (std::size_t k = 0; k < N; ++k) {
      if (keys[k] != key) continue;
      if ((seen & (1u << k)) == 0) {
        seen |= 1u << k;
        fn(k, field.value());
      }
      break;
    }
  }
  return seen;
}

// Fails naming the first of `names` whose bit (k for names[k]) is not in
// `seen`: a field the record lacks.
void RequireFields(std::uint32_t seen, std::initializer_list<const char*> names, Cursor* at) {
  std::uint32_t bit = 1;
  for (const char* name : names) {
    if ((seen & bit) == 0) {
      at->field = name;
      at->Fail("missing");
    }
    bit <<= 1;
  }
}

// The requested scalar fields of one record (strings and booleans), taken as
// the record's fields come and kept in the request's order; the first of a
// repeated key counts, and a field of another type is not kept.
class RequestedFields {
 public:
  explicit RequestedFields(const std::vector<std::string>& names)
      : names_(names), taken_(names.size()), values_(names.size()) {}

  // Starts a record.
  void Clear() {
    std::fill(taken_.begin(), taken_.end(), false);
    for (std::optional<RecordField>& value : values_) value.reset();
  }
  // The request's index of `key`, -1 when not requested or already taken.
  int Claim(std::string_view key) {
    for (std::size_t j = 0; j < names_.size(); ++j) {
      if (names_[j] != key) continue;
      if (taken_[j]) return -1;
      taken_[j] = true;
      return static_cast<int>(j);
    }
    return -1;
  }
  void Take(int j, od::value value, Cursor* at) {
    at->field = names_[j];
    od::json_type type;
    if (value.type().get(type)) at->Fail("invalid JSON");
    if (type == od::json_type::string) {
      values_[j] = RecordField{names_[j], std::string(RequireString(value, *at)), false};
    } else if (type == od::json_type::boolean) {
      bool b = false;
      if (value.get_bool().get(b)) at->Fail("expected a boolean");
      values_[j] = RecordField{names_[j], b ? "true" : "false", true};
    }
  }
  // A string value a record also reads for itself (its token).
  void TakeText(int j, std::string_view text) { values_[j] = RecordField{names_[j], std::string(text), false}; }
  std::vector<RecordField> Fields() const {
    std::vector<RecordField> fields;
    for (const std::optional<RecordField>& value : values_)
      if (value) fields.push_back(*value);
    return fields;
  }

 private:
  const std::vector<std::string>& names_;
  std::vector<bool> taken_;
  std::vector<std::optional<RecordField>> values_;
};

// Records by token, over views that outlive the table: open addressing,
// values in insertion order (std::unordered_map's node per record and its
// pointer chase were a fifth of a map's load).
template <typename Value>
class TokenTable {
 public:
  // False (and nothing added) when the token is there already.
  bool Insert(std::string_view token, Value value) {
    if (2 * (keys_.size() + 1) > slots_.size()) Grow();
    std::size_t slot = Hash(token) & (slots_.size() - 1);
    for (; slots_[slot] != 0; slot = (slot + 1) & (slots_.size() - 1))
      if (keys_[slots_[slot] - 1] == token) return false;
    keys_.push_back(token);
    values_.push_back(std::move(value));
    slots_[slot] = static_cast<std::uint32_t>(keys_.size());
    return true;
  }
  const Value* Find(std::string_view token) const {
    if (slots_.empty()) return nullptr;
    for (std::size_t slot = Hash(token) & (slots_.size() - 1); slots_[slot] != 0;
         slot = (slot + 1) & (slots_.size() - 1))
      if (keys_[slots_[slot] - 1] == token) return &values_[slots_[slot] - 1];
    return nullptr;
  }

 private:
  // Eight bytes a step, each folded in by a multiply (murmur's constants).
  static std::uint64_t Hash(std::string_view text) {
    std::uint64_t h = 0x9e3779b97f4a7c15ull ^ text.size();
    std::size_t i = 0;
    for (; i + 8 <= text.size(); i += 8) {
      std::uint64_t word;
      std::memcpy(&word, text.data() + i, 8);
      h = (h ^ word) * 0xff51afd7ed558ccdull;
      h ^= h >> 32;
    }
    std::uint64_t tail = 0;
    std::memcpy(&tail, text.data() + i, text.size() - i);
    h = (h ^ tail) * 0xc4ceb9fe1a85ec53ull;
    return h ^ (h >> 29);
  }
  void Grow() {
    std::vector<std::uint32_t> slots(std::max<std::size_t>(64, 2 * slots_.size()), 0);
    for (std::uint32_t k = 1; k <= keys_.size(); ++k) {
      std::size_t slot = Hash(keys_[k - 1]) & (slots.size() - 1);
      while (slots[slot] != 0) slot = (slot + 1) & (slots.size() - 1);
      slots[slot] = k;
    }
    slots_ = std::move(slots);
  }

  std::vector<std::uint32_t> slots_;  // 1 + an index of keys_ and values_; 0: empty
  std::vector<std::string_view> keys_;
  std::vector<Value> values_;
};

// A token, as a view of the document itself when it has no escape (all of a
// map's, in practice: a std::string of each was a heap allocation per
// token), else unescaped into `owned`, which keeps it. The value is
// not consumed in the first case: the iteration skips it.
std::string_view TokenView(od::value value, const Cursor& at, std::deque<std::string>* owned) {
  const std::string_view raw = value.raw_json_token();  // the string's quotes included
  if (raw.size() >= 2 && raw[0] == '"') {
    const std::size_t close = raw.find('"', 1);
    if (close != std::string_view::npos) {
      const std::string_view text = raw.substr(1, close - 1);
      if (text.find('\\') == std::string_view::npos) return text;
    }
  }
  return owned->emplace_back(RequireString(value, at));
}

// A run of the pass's token list: [first, first + count).
struct TokenRun {
  std::size_t first = 0, count = 0;
};

// An array of tokens, as TokenView's views, appended to *out.
TokenRun AppendTokenArray(od::value value, const Cursor& at, std::deque<std::string>* owned,
                          std::vector<std::string_view>* out) {
  od::array array;
  if (value.get_array().get(array)) at.Fail("expected an array of tokens");
  const std::size_t first = out->size();
  for (od::value element : array) out->push_back(TokenView(element, at, owned));
  return {first, out->size() - first};
}

// GEOS validity of one polygon. Rings with fewer than 3 vertices cannot form a
// valid polygon (and GEOS refuses to build them).
class ValidityChecker {
 public:
  ValidityChecker() : context_(GEOS_init_r()) {}
  ~ValidityChecker() { GEOS_finish_r(context_); }
  ValidityChecker(const ValidityChecker&) = delete;
  ValidityChecker& operator=(const ValidityChecker&) = delete;

  bool IsValid(const Polygon2& polygon) const {
    if (polygon.exterior.size() < 3) return false;
    for (const Ring& hole : polygon.holes)
      if (hole.size() < 3) return false;
    GEOSGeometry* shell = MakeRing(polygon.exterior);
    if (shell == nullptr) return false;
    std::vector<GEOSGeometry*> holes;
    for (const Ring& ring : polygon.holes) {
      GEOSGeometry* hole = MakeRing(ring);
      if (hole == nullptr) {
        GEOSGeom_destroy_r(context_, shell);
        for (GEOSGeometry* h : holes) GEOSGeom_destroy_r(context_, h);
        return false;
      }
      holes.push_back(hole);
    }
    // createPolygon takes ownership of shell and holes.
    GEOSGeometry* geometry = GEOSGeom_createPolygon_r(context_, shell, holes.data(),
                                                      static_cast<unsigned>(holes.size()));
    if (geometry == nullptr) return false;
    const char valid = GEOSisValid_r(context_, geometry);
    GEOSGeom_destroy_r(context_, geometry);
    return valid == 1;
  }

 private:
  GEOSGeometry* MakeRing(const Ring& ring) const {
    const unsigned n = static_cast<unsigned>(ring.size());
    GEOSCoordSequence* sequence = GEOSCoordSeq_create_r(context_, n + 1, 2);
    if (sequence == nullptr) return nullptr;
    for (unsigned i = 0; i <= n; ++i) {
      const Point2& p = ring[i % n];  // GEOS wants the ring closed explicitly
      GEOSCoordSeq_setXY_r(context_, sequence, i, p.x(), p.y());
    }
    return GEOSGeom_createLinearRing_r(context_, sequence);  // owns `sequence`
  }

  GEOSContextHandle_t context_;
};

}  // namespace

std::filesystem::path MapExpansionPath(const std::filesystem::path& dataroot,
                                       const std::string& location) {
  const std::filesystem::path relative = std::filesystem::path("maps") / "expansion" / (location + ".json");
  if (!IsPlainFileName(location) || !ResolvesInside(dataroot, relative))
    throw InputError(dataroot / relative, "log location '" + location +
                                              "' names a map file outside the dataroot");
  return dataroot / relative;
}

MapLayers LoadMapLayers(const std::filesystem::path& path, const MapLayerRequest& request) {
  simdjson::padded_string json;
  if (std::filesystem::exists(path)) RequireRegularFile(path);
  if (simdjson::padded_string::load(path.string()).get(json))
    throw InputError(path, "cannot read map expansion file");
  Cursor at{&path, nullptr, 0, {}};
  const auto requested = [](const std::vector<std::string>& names, const char* layer) {
    return std::find(names.begin(), names.end(), layer) != names.end();
  };
  // What the pass keeps: nodes as points; polygons and lines as runs of node
  // tokens; the layers' records as runs of polygon or line tokens. Polygons
  // come before their nodes in the devkit's files, so the links are resolved
  // after the pass. Tokens are views of `json` (or of owned_tokens): both
  // outlive the maps.
  struct Shape {
    std::string_view token;
    TokenRun ring;                       // a polygon's exterior, a line's nodes
    std::size_t first_hole = 0, num_holes = 0;  // into hole_runs
  };
  struct LinkRecord {
    std::string token;  // "" when the record has none
    std::vector<RecordField> fields;
    TokenRun links;
  };
  std::deque<std::string> owned_tokens;
  std::vector<std::string_view> tokens;  // every run's
  std::vector<TokenRun> hole_runs;
  TokenTable<Point2> nodes;
  std::vector<Shape> polygon_shapes, line_shapes;
  std::array<std::vector<LinkRecord>, kPolygonLayers.size()> polygon_records;
  std::array<std::vector<LinkRecord>, kLineLayers.size()> line_records;
  bool has_node = false, has_polygon = false, has_line = false;
  std::array<bool, kPolygonLayers.size()> has_polygon_layer{};
  std::array<bool, kLineLayers.size()> has_line_layer{};
  RequestedFields fields(request.record_fields);

  // A layer record: its token, requested fields and the tokens under
  // `link_key` (an array when `link_is_array`, else one token).
  const auto read_link_record = [&](od::object& record, const char* link_key, bool link_is_array) {
    LinkRecord out;
    fields.Clear();
    bool has_token = false, linked = false;
    for (od::field field : record) {
      const std::string_view key = field.unescaped_key();
      const int slot = fields.Claim(key);
      od::value value = field.value();
      if (key == "token" && !has_token) {
        has_token = true;
        at.field = "token";
        out.token = std::string(RequireString(value, at));
        if (slot >= 0) fields.TakeText(slot, out.token);
      } else if (key == link_key && !linked) {
        at.field = link_key;
        if (link_is_array) {
          out.links = AppendTokenArray(value, at, &owned_tokens, &tokens);
        } else {
          out.links = {tokens.size(), 1};
          tokens.push_back(TokenView(value, at, &owned_tokens));
          if (slot >= 0) fields.TakeText(slot, tokens.back());
        }
        linked = true;
      } else if (slot >= 0) {
        fields.Take(slot, value, &at);
      }
    }
    if (!linked) {
      at.field = link_key;
      at.Fail("missing");
    }
    out.fields = fields.Fields();
    return out;
  };

  // A polygon's "holes": {"node_tokens": [...]} objects, each a run of
  // hole_runs.
  const auto read_holes = [&](od::value value) {
    at.field = "holes";
    od::array holes;
    if (value.get_array().get(holes)) at.Fail("expected an array of holes");
    for (od::value hole : holes) {
      od::object hole_object;
      if (hole.get_object().get(hole_object)) at.Fail("expected {\"node_tokens\": [...]}");
      const auto read = [&](std::size_t, od::value nodes) {
        at.field = "node_tokens";
        hole_runs.push_back(AppendTokenArray(nodes, at, &owned_tokens, &tokens));
      };
      RequireFields(ForEachField(hole_object, std::array<std::string_view, 1>{"node_tokens"}, read),
                    {"node_tokens"}, &at);
      at.field = "holes";
    }
  };

  std::string top_key;
  try {
    od::parser parser;
    od::document doc = parser.iterate(json);
    od::object top;
    if (const simdjson::error_code error = doc.get_object().get(top); error)
      at.Fail(error == simdjson::INCORRECT_TYPE ? std::string("not a JSON object (map expansion)")
                                                : std::string("invalid JSON: ") + simdjson::error_message(error));
    bool has_version = false;
    for (od::field field : top) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      // A layer skipped, too, is named when it is malformed; a copy: the
      // key's bytes are the parser's, gone by the time the error is caught.
      top_key.assign(key);
      at.field = top_key;
      // Version: absent in early 1.0 files; anything 1.0 .. 1.3 reads the
      // same for these layers.
      if (key == "version") {
        if (has_version) continue;
        has_version = true;
        at.field = "version";
        const std::string_view text = RequireString(value, at);
        if (text != "1.0" && text != "1.1" && text != "1.2" && text != "1.3")
          at.Fail("unsupported version \"" + std::string(text) + "\" (expected 1.0 .. 1.3)");
        at.field = {};
      } else if (key == "node") {
        if (has_node) continue;
        has_node = true;
        ForEachRecordOf(value, "node", &at, [&](od::object& record, std::size_t) {
          std::string_view token;
          double xy[2] = {0, 0};
          const auto read = [&](std::size_t k, od::value v) {
            at.field = k == 0 ? "token" : k == 1 ? "x" : "y";
            if (k == 0)
              token = TokenView(v, at, &owned_tokens);
            else
              xy[k - 1] = RequireDouble(v, at);
          };
          const std::uint32_t seen = ForEachField(record, std::array<std::string_view, 3>{"token", "x", "y"}, read);
          RequireFields(seen, {"token", "x", "y"}, &at);
          if (!nodes.Insert(token, Point2(xy[0], xy[1]))) {
            at.field = "token";
            at.Fail("duplicate token");
          }
        });
      } else if (key == "polygon") {
        if (has_polygon) continue;
        has_polygon = true;
        ForEachRecordOf(value, "polygon", &at, [&](od::object& record, std::size_t) {
          Shape shape;
          const auto read = [&](std::size_t k, od::value v) {
            if (k == 0) {
              at.field = "token";
              shape.token = TokenView(v, at, &owned_tokens);
            } else if (k == 1) {
              at.field = "exterior_node_tokens";
              shape.ring = AppendTokenArray(v, at, &owned_tokens, &tokens);
            } else {
              shape.first_hole = hole_runs.size();
              read_holes(v);
              shape.num_holes = hole_runs.size() - shape.first_hole;
            }
          };
          const std::uint32_t seen = ForEachField(
              record, std::array<std::string_view, 3>{"token", "exterior_node_tokens", "holes"}, read);
          RequireFields(seen, {"token", "exterior_node_tokens", "holes"}, &at);
          polygon_shapes.push_back(shape);
        });
      } else if (key == "line") {
        // Read only for the line layers.
        if (has_line || request.line_layers.empty()) continue;
        has_line = true;
        ForEachRecordOf(value, "line", &at, [&](od::object& record, std::size_t) {
          Shape shape;
          const auto read = [&](std::size_t k, od::value v) {
            at.field = k == 0 ? "token" : "node_tokens";
            if (k == 0)
              shape.token = TokenView(v, at, &owned_tokens);
            else
              shape.ring = AppendTokenArray(v, at, &owned_tokens, &tokens);
          };
          const std::uint32_t seen = ForEachField(record, std::array<std::string_view, 2>{"token", "node_tokens"}, read);
          RequireFields(seen, {"token", "node_tokens"}, &at);
          line_shapes.push_back(shape);
        });
      } else {
        // The polygon layers (the paper's four always, the others when asked
        // for: a lane or road segment index costs load time and memory nobody
        // else needs), the line layers when asked for; the rest is skipped.
        const auto polygon_layer = std::find(kPolygonLayers.begin(), kPolygonLayers.end(), key);
        const auto line_layer = std::find(kLineLayers.begin(), kLineLayers.end(), key);
        if (polygon_layer != kPolygonLayers.end()) {
          const std::size_t l = static_cast<std::size_t>(polygon_layer - kPolygonLayers.begin());
          const char* layer = kPolygonLayers[l];
          if (has_polygon_layer[l] || (l >= kNumPaperLayers && !requested(request.polygon_layers, layer)))
            continue;
          has_polygon_layer[l] = true;
          const bool by_list = l == 0;  // drivable_area: polygon_tokens
          ForEachRecordOf(value, layer, &at, [&](od::object& record, std::size_t) {
            polygon_records[l].push_back(
                read_link_record(record, by_list ? "polygon_tokens" : "polygon_token", by_list));
          });
        } else if (line_layer != kLineLayers.end()) {
          const std::size_t l = static_cast<std::size_t>(line_layer - kLineLayers.begin());
          const char* layer = kLineLayers[l];
          if (has_line_layer[l] || !requested(request.line_layers, layer)) continue;
          has_line_layer[l] = true;
          ForEachRecordOf(value, layer, &at, [&](od::object& record, std::size_t) {
            line_records[l].push_back(read_link_record(record, "line_token", false));
          });
        }
      }
    }
    // Anything after the top-level object is malformed.
    at.field = {};
    if (!doc.current_location().error()) at.Fail("invalid JSON: content after the top-level object");
  } catch (const simdjson::simdjson_error& e) {
    at.Fail(std::string("invalid JSON: ") + e.what());
  }

  at.layer = nullptr;
  for (const auto& [present, layer] : {std::pair{has_node, "node"}, std::pair{has_polygon, "polygon"},
                                       std::pair{has_polygon_layer[0], kPolygonLayers[0]},
                                       std::pair{has_polygon_layer[1], kPolygonLayers[1]},
                                       std::pair{has_polygon_layer[2], kPolygonLayers[2]},
                                       std::pair{has_polygon_layer[3], kPolygonLayers[3]}}) {
    if (present) continue;
    at.field = layer;
    at.Fail("missing layer");
  }

  // The links, in file order within each layer.
  const auto resolve_nodes = [&](TokenRun run) {
    std::vector<Point2> points;
    points.reserve(run.count);
    for (std::size_t i = run.first; i < run.first + run.count; ++i) {
      const Point2* node = nodes.Find(tokens[i]);
      if (node == nullptr) at.Fail("token " + std::string(tokens[i]) + " names no record in layer node");
      points.push_back(*node);
    }
    return points;
  };
  const auto resolve_ring = [&](TokenRun run) {
    Ring ring = resolve_nodes(run);
    // Some map rings repeat the first node at the end; our rings are open.
    if (ring.size() > 1 && ring.front() == ring.back()) ring.pop_back();
    return ring;
  };
  TokenTable<Polygon2> polygons;
  for (std::size_t i = 0; i < polygon_shapes.size(); ++i) {
    const Shape& shape = polygon_shapes[i];
    at.layer = "polygon";
    at.index = i;
    at.field = "exterior_node_tokens";
    Polygon2 polygon;
    polygon.exterior = resolve_ring(shape.ring);
    at.field = "node_tokens";
    for (std::size_t h = shape.first_hole; h < shape.first_hole + shape.num_holes; ++h)
      polygon.holes.push_back(resolve_ring(hole_runs[h]));
    if (!polygons.Insert(shape.token, std::move(polygon))) {
      at.field = "token";
      at.Fail("duplicate token");
    }
  }

  MapLayers result;
  const ValidityChecker checker;
  for (std::size_t l = 0; l < kPolygonLayers.size(); ++l) {
    const char* layer = kPolygonLayers[l];
    for (std::size_t r = 0; r < polygon_records[l].size(); ++r) {
      const LinkRecord& record = polygon_records[l][r];
      at.layer = layer;
      at.index = r;
      at.field = l == 0 ? "polygon_tokens" : "polygon_token";
      for (std::size_t i = record.links.first; i < record.links.first + record.links.count; ++i) {
        const Polygon2* found = polygons.Find(tokens[i]);
        if (found == nullptr)
          at.Fail("token " + std::string(tokens[i]) + " names no record in layer polygon");
        scene::MapPolygon polygon;
        polygon.layer = layer;
        polygon.world = *found;
        polygon.valid = checker.IsValid(polygon.world);
        polygon.token = record.token;
        polygon.fields = record.fields;
        result.polygons.push_back(std::move(polygon));
      }
    }
  }
  if (has_line) {
    TokenTable<std::vector<Point2>> lines;
    for (std::size_t i = 0; i < line_shapes.size(); ++i) {
      at.layer = "line";
      at.index = i;
      at.field = "node_tokens";
      if (!lines.Insert(line_shapes[i].token, resolve_nodes(line_shapes[i].ring))) {
        at.field = "token";
        at.Fail("duplicate token");
      }
    }
    for (std::size_t l = 0; l < kLineLayers.size(); ++l) {
      for (std::size_t r = 0; r < line_records[l].size(); ++r) {
        LinkRecord& record = line_records[l][r];
        at.layer = kLineLayers[l];
        at.index = r;
        at.field = "line_token";
        const std::string_view token = tokens[record.links.first];
        const std::vector<Point2>* found = lines.Find(token);
        if (found == nullptr) at.Fail("token " + std::string(token) + " names no record in layer line");
        if (found->empty()) continue;  // a line with no node draws nothing
        result.lines.push_back({kLineLayers[l], *found, std::move(record.token), std::move(record.fields)});
      }
    }
  }
  return result;
}

std::vector<scene::MapPolygon> LoadMapExpansion(const std::filesystem::path& path) {
  return LoadMapLayers(path, {}).polygons;
}

}  // namespace bev::dataset::nuscenes
