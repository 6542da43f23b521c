#include "dataset/nuscenes/map_expansion.h"

#include <geos_c.h>
#include <simdjson.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <deque>
#include <string_view>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::dataset::nuscenes {
namespace {

namespace od = simdjson::ondemand;

// Polygon layers beyond the paper's four (record field polygon_token) and the
// line layers (line_token), in the order they are read.
constexpr const char* kExtraPolygonLayers[] = {"road_segment", "road_block", "lane", "stop_line"};
constexpr const char* kLineLayers[] = {"road_divider", "lane_divider"};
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

// Calls fn(object, index) for each element of the array `layer` of the
// top-level object. A layer that is absent is an error.
template <typename F>
void ForEachInLayer(od::object& top, const char* layer, Cursor* at, F fn) {
  at->layer = nullptr;
  at->field = layer;
  od::value value;
  if (top.find_field_unordered(layer).get(value)) at->Fail("missing layer");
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

// Whether the top-level object has a field `layer` (the layers newer than the
// paper's are optional: synthetic and older maps may lack them).
bool HasLayer(od::object& top, const char* layer) {
  od::value value;
  return !top.find_field_unordered(layer).get(value);
}

// Field `name` of `object` in any order (ondemand would otherwise need the
// file's key order).
od::value RequireField(od::object& object, const char* name, Cursor* at) {
  at->field = name;
  od::value value;
  if (object.find_field_unordered(name).get(value)) at->Fail("missing");
  return value;
}

// The record's own token, for the vector output's source tokens; absent = ""
// (the labels do not need it, so a map without record tokens still reads).
std::string RecordToken(od::object& object, Cursor* at) {
  at->field = "token";
  od::value value;
  const simdjson::error_code error = object.find_field_unordered("token").get(value);
  if (error == simdjson::NO_SUCH_FIELD) return "";
  if (error) at->Fail(std::string("invalid JSON: ") + simdjson::error_message(error));
  return std::string(RequireString(value, *at));
}

// The requested scalar fields of a record (strings and booleans).
std::vector<RecordField> RecordFields(od::object& object, const std::vector<std::string>& names, Cursor* at) {
  std::vector<RecordField> fields;
  for (const std::string& name : names) {
    at->field = name;
    od::value value;
    const simdjson::error_code error = object.find_field_unordered(name).get(value);
    if (error == simdjson::NO_SUCH_FIELD) continue;
    if (error) at->Fail(std::string("invalid JSON: ") + simdjson::error_message(error));
    od::json_type type;
    if (value.type().get(type)) at->Fail("invalid JSON");
    if (type == od::json_type::string) {
      fields.push_back({name, std::string(RequireString(value, *at)), false});
    } else if (type == od::json_type::boolean) {
      bool b = false;
      if (value.get_bool().get(b)) at->Fail("expected a boolean");
      fields.push_back({name, b ? "true" : "false", true});
    }
  }
  return fields;
}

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

// An array of tokens, as TokenView's views, into *out.
void RequireTokenArray(od::value value, const Cursor& at, std::deque<std::string>* owned,
                       std::vector<std::string_view>* out) {
  od::array array;
  if (value.get_array().get(array)) at.Fail("expected an array of tokens");
  out->clear();
  for (od::value element : array) out->push_back(TokenView(element, at, owned));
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
  // Validate the whole document first: simdjson 3.0's on-demand
  // find_field_unordered assumes the part of an object it already passed is
  // well formed when it wraps around, and malformed JSON there is undefined
  // behaviour (a fuzz finding, fuzz/README.md). The DOM parse is transient:
  // about twice the file size, once per map file.
  {
    simdjson::dom::parser validator;
    if (const simdjson::error_code error = validator.parse(json).error(); error)
      at.Fail(std::string("invalid JSON: ") + simdjson::error_message(error));
  }
  MapLayers result;
  std::vector<scene::MapPolygon>& out = result.polygons;
  std::vector<scene::MapLine>& line_out = result.lines;
  try {
    od::parser parser;
    od::document doc = parser.iterate(json);
    od::object top;
    if (doc.get_object().get(top)) at.Fail("not a JSON object (map expansion)");

    // Version: absent in early 1.0 files; anything 1.0 .. 1.3 reads the same
    // for the polygon layers.
    {
      od::value version;
      // Only NO_SUCH_FIELD means "absent": after any other error (malformed
      // JSON) the iterator is abandoned, and using it again is undefined
      // behaviour inside simdjson (a fuzz finding, fuzz/README.md).
      const simdjson::error_code error = top.find_field_unordered("version").get(version);
      if (error != simdjson::SUCCESS && error != simdjson::NO_SUCH_FIELD)
        at.Fail(std::string("invalid JSON: ") + simdjson::error_message(error));
      if (error == simdjson::SUCCESS) {
        at.field = "version";
        const std::string_view text = RequireString(version, at);
        if (text != "1.0" && text != "1.1" && text != "1.2" && text != "1.3")
          at.Fail("unsupported version \"" + std::string(text) + "\" (expected 1.0 .. 1.3)");
      }
      at.field = {};
    }

    // Tokens are views of `json` (or of owned_tokens): both outlive the maps.
    std::deque<std::string> owned_tokens;
    std::vector<std::string_view> tokens;  // one record's list, reused
    TokenTable<Point2> nodes;
    ForEachInLayer(top, "node", &at, [&](od::object& record, std::size_t) {
      // Read in file order: token, x, y are the node's only keys.
      const std::string_view token = TokenView(RequireField(record, "token", &at), at, &owned_tokens);
      const double x = RequireDouble(RequireField(record, "x", &at), at);
      const double y = RequireDouble(RequireField(record, "y", &at), at);
      if (!nodes.Insert(token, Point2(x, y))) {
        at.field = "token";
        at.Fail("duplicate token");
      }
    });

    const auto resolve_ring = [&](const std::vector<std::string_view>& tokens) {
      Ring ring;
      ring.reserve(tokens.size());
      for (const std::string_view token : tokens) {
        const Point2* node = nodes.Find(token);
        if (node == nullptr) at.Fail("token " + std::string(token) + " names no record in layer node");
        ring.push_back(*node);
      }
      // Some map rings repeat the first node at the end; our rings are open.
      if (ring.size() > 1 && ring.front() == ring.back()) ring.pop_back();
      return ring;
    };

    TokenTable<Polygon2> polygons;
    ForEachInLayer(top, "polygon", &at, [&](od::object& record, std::size_t) {
      const std::string_view token = TokenView(RequireField(record, "token", &at), at, &owned_tokens);
      Polygon2 polygon;
      RequireTokenArray(RequireField(record, "exterior_node_tokens", &at), at, &owned_tokens, &tokens);
      polygon.exterior = resolve_ring(tokens);
      od::array holes;
      if (RequireField(record, "holes", &at).get_array().get(holes))
        at.Fail("expected an array of holes");
      for (od::value hole : holes) {
        od::object hole_object;
        if (hole.get_object().get(hole_object)) at.Fail("expected {\"node_tokens\": [...]}");
        RequireTokenArray(RequireField(hole_object, "node_tokens", &at), at, &owned_tokens, &tokens);
        polygon.holes.push_back(resolve_ring(tokens));
        at.field = "holes";
      }
      if (!polygons.Insert(token, std::move(polygon))) {
        at.field = "token";
        at.Fail("duplicate token");
      }
    });

    const ValidityChecker checker;
    const auto emit = [&](std::string_view polygon_token, const char* layer, std::string_view record_token,
                          const std::vector<RecordField>& fields) {
      const Polygon2* found = polygons.Find(polygon_token);
      if (found == nullptr)
        at.Fail("token " + std::string(polygon_token) + " names no record in layer polygon");
      scene::MapPolygon polygon;
      polygon.layer = layer;
      polygon.world = *found;
      polygon.valid = checker.IsValid(polygon.world);
      polygon.token = record_token;
      polygon.fields = fields;
      out.push_back(std::move(polygon));
    };
    ForEachInLayer(top, "drivable_area", &at, [&](od::object& record, std::size_t) {
      const std::string record_token = RecordToken(record, &at);
      const std::vector<RecordField> fields = RecordFields(record, request.record_fields, &at);
      RequireTokenArray(RequireField(record, "polygon_tokens", &at), at, &owned_tokens, &tokens);
      for (const std::string_view token : tokens) emit(token, "drivable_area", record_token, fields);
    });
    for (const char* layer : {"ped_crossing", "walkway", "carpark_area"}) {
      ForEachInLayer(top, layer, &at, [&](od::object& record, std::size_t) {
        const std::string record_token = RecordToken(record, &at);
        const std::vector<RecordField> fields = RecordFields(record, request.record_fields, &at);
        emit(TokenView(RequireField(record, "polygon_token", &at), at, &owned_tokens), layer,
             record_token, fields);
      });
    }
    // The other polygon layers, read only when asked for: a lane or road
    // segment index costs load time and memory nobody else needs.
    for (const char* layer : kExtraPolygonLayers) {
      if (std::find(request.polygon_layers.begin(), request.polygon_layers.end(), layer) ==
              request.polygon_layers.end() ||
          !HasLayer(top, layer))
        continue;
      ForEachInLayer(top, layer, &at, [&](od::object& record, std::size_t) {
        const std::string record_token = RecordToken(record, &at);
        const std::vector<RecordField> fields = RecordFields(record, request.record_fields, &at);
        emit(TokenView(RequireField(record, "polygon_token", &at), at, &owned_tokens), layer,
             record_token, fields);
      });
    }
    if (!request.line_layers.empty() && HasLayer(top, "line")) {
      TokenTable<std::vector<Point2>> lines;
      ForEachInLayer(top, "line", &at, [&](od::object& record, std::size_t) {
        const std::string_view token = TokenView(RequireField(record, "token", &at), at, &owned_tokens);
        std::vector<Point2> points;
        RequireTokenArray(RequireField(record, "node_tokens", &at), at, &owned_tokens, &tokens);
        for (const std::string_view node : tokens) {
          const Point2* found = nodes.Find(node);
          if (found == nullptr) at.Fail("token " + std::string(node) + " names no record in layer node");
          points.push_back(*found);
        }
        if (!lines.Insert(token, std::move(points))) {
          at.field = "token";
          at.Fail("duplicate token");
        }
      });
      for (const char* layer : kLineLayers) {
        if (std::find(request.line_layers.begin(), request.line_layers.end(), layer) ==
                request.line_layers.end() ||
            !HasLayer(top, layer))
          continue;
        ForEachInLayer(top, layer, &at, [&](od::object& record, std::size_t) {
          const std::string record_token = RecordToken(record, &at);
          std::vector<RecordField> fields = RecordFields(record, request.record_fields, &at);
          const std::string_view token = TokenView(RequireField(record, "line_token", &at), at, &owned_tokens);
          const std::vector<Point2>* found = lines.Find(token);
          if (found == nullptr) at.Fail("token " + std::string(token) + " names no record in layer line");
          if (found->empty()) return;  // a line with no node draws nothing
          line_out.push_back({layer, *found, record_token, std::move(fields)});
        });
      }
    }
  } catch (const simdjson::simdjson_error& e) {
    at.Fail(std::string("invalid JSON: ") + e.what());
  }
  return result;
}

std::vector<scene::MapPolygon> LoadMapExpansion(const std::filesystem::path& path) {
  return LoadMapLayers(path, {}).polygons;
}

}  // namespace bev::dataset::nuscenes
