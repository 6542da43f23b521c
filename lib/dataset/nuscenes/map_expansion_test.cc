#include "dataset/nuscenes/map_expansion.h"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "core/input_error.h"
#include "testing/testing.h"

namespace bev::dataset::nuscenes {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A hand-made map, global metres:
// - "L": concave L-shape (0,0) (10,0) (10,4) (4,4) (4,10) (0,10), with a
//   square hole (1,1)-(3,3); its exterior lists the first node again at the
//   end, as some map files do. Valid.
// - "bowtie": (20,0) (22,2) (22,0) (20,2), self-intersecting. Invalid.
// - "outside_hole": square (30,0)-(32,2) whose hole (40,0)-(41,1) lies
//   outside the shell. Invalid.
// - "tri": triangle (50,0) (52,0) (51,3). Valid.
// Layers: drivable_area record 0 -> [L, bowtie], record 1 -> [tri];
// ped_crossing -> tri; walkway -> outside_hole; carpark_area -> L.
json HandMap() {
  const auto node = [](const std::string& token, double x, double y) {
    return json{{"token", token}, {"x", x}, {"y", y}};
  };
  json nodes = json::array({node("a0", 0, 0), node("a1", 10, 0), node("a2", 10, 4),
                            node("a3", 4, 4), node("a4", 4, 10), node("a5", 0, 10),
                            node("h0", 1, 1), node("h1", 3, 1), node("h2", 3, 3),
                            node("h3", 1, 3), node("b0", 20, 0), node("b1", 22, 2),
                            node("b2", 22, 0), node("b3", 20, 2), node("o0", 30, 0),
                            node("o1", 32, 0), node("o2", 32, 2), node("o3", 30, 2),
                            node("q0", 40, 0), node("q1", 41, 0), node("q2", 41, 1),
                            node("q3", 40, 1), node("t0", 50, 0), node("t1", 52, 0),
                            node("t2", 51, 3)});
  const auto polygon = [](const std::string& token, std::vector<std::string> exterior,
                          std::vector<std::vector<std::string>> holes) {
    json hole_list = json::array();
    for (const auto& h : holes) hole_list.push_back({{"node_tokens", h}});
    return json{{"token", token}, {"exterior_node_tokens", exterior}, {"holes", hole_list}};
  };
  json polygons = json::array(
      {polygon("L", {"a0", "a1", "a2", "a3", "a4", "a5", "a0"}, {{"h0", "h1", "h2", "h3"}}),
       polygon("bowtie", {"b0", "b1", "b2", "b3"}, {}),
       polygon("outside_hole", {"o0", "o1", "o2", "o3"}, {{"q0", "q1", "q2", "q3"}}),
       polygon("tri", {"t0", "t1", "t2"}, {})});
  return json{
      {"node", nodes},
      {"line", json::array()},
      {"polygon", polygons},
      {"drivable_area",
       {{{"token", "d0"}, {"polygon_tokens", {"L", "bowtie"}}},
        {{"token", "d1"}, {"polygon_tokens", {"tri"}}}}},
      {"ped_crossing", {{{"token", "pc0"}, {"polygon_token", "tri"}, {"road_segment_token", ""}}}},
      {"walkway", {{{"token", "w0"}, {"polygon_token", "outside_hole"}}}},
      {"carpark_area", {{{"token", "c0"}, {"polygon_token", "L"}, {"orientation", 0.5}}}},
      {"canvas_edge", {100.0, 100.0}}};
}

fs::path WriteText(const std::string& text) {
  const fs::path path = testing::MakeTempDir("nusc-map") / "hand.json";
  std::ofstream(path) << text;
  return path;
}

fs::path WriteMap(const json& map) { return WriteText(map.dump(1)); }

void ExpectRing(const geom::Ring& ring, const std::vector<geom::Point2>& expected) {
  ASSERT_EQ(ring.size(), expected.size());
  for (std::size_t i = 0; i < ring.size(); ++i) EXPECT_EQ(ring[i], expected[i]) << "vertex " << i;
}

void ExpectHandMapPolygons(const std::vector<scene::MapPolygon>& polygons) {
  ASSERT_EQ(polygons.size(), 6u);
  // drivable_area: L, bowtie, tri
  EXPECT_EQ(polygons[0].layer, "drivable_area");
  ExpectRing(polygons[0].world.exterior, {{0, 0}, {10, 0}, {10, 4}, {4, 4}, {4, 10}, {0, 10}});
  ASSERT_EQ(polygons[0].world.holes.size(), 1u);
  ExpectRing(polygons[0].world.holes[0], {{1, 1}, {3, 1}, {3, 3}, {1, 3}});
  EXPECT_TRUE(polygons[0].valid);
  EXPECT_EQ(polygons[1].layer, "drivable_area");
  EXPECT_FALSE(polygons[1].valid);  // bow-tie
  EXPECT_EQ(polygons[2].layer, "drivable_area");
  ExpectRing(polygons[2].world.exterior, {{50, 0}, {52, 0}, {51, 3}});
  EXPECT_TRUE(polygons[2].valid);
  // ped_crossing: tri
  EXPECT_EQ(polygons[3].layer, "ped_crossing");
  EXPECT_TRUE(polygons[3].valid);
  // walkway: the shell whose hole lies outside it
  EXPECT_EQ(polygons[4].layer, "walkway");
  EXPECT_EQ(polygons[4].world.holes.size(), 1u);
  EXPECT_FALSE(polygons[4].valid);
  // carpark: L again
  EXPECT_EQ(polygons[5].layer, "carpark_area");
  EXPECT_EQ(polygons[5].world.exterior.size(), 6u);
  EXPECT_TRUE(polygons[5].valid);
  // Each polygon carries its layer record's token (the vector output's source).
  EXPECT_EQ(polygons[0].token, "d0");
  EXPECT_EQ(polygons[1].token, "d0");
  EXPECT_EQ(polygons[2].token, "d1");
  EXPECT_EQ(polygons[3].token, "pc0");
  EXPECT_EQ(polygons[5].token, "c0");
}

TEST(MapExpansionTest, Version10WithoutVersionKey) {
  ExpectHandMapPolygons(LoadMapExpansion(WriteMap(HandMap())));
}

TEST(MapExpansionTest, Version13ReadsTheSame) {
  json map = HandMap();
  map["version"] = "1.3";
  map["lane_connector"] = json::array();
  ExpectHandMapPolygons(LoadMapExpansion(WriteMap(map)));
  map["version"] = "1.0";
  ExpectHandMapPolygons(LoadMapExpansion(WriteMap(map)));
}

TEST(MapExpansionTest, KeyOrderDoesNotMatter) {
  // nlohmann sorts keys, so write the layers before node/polygon by hand.
  const json map = HandMap();
  std::string text = "{";
  for (const char* key : {"walkway", "carpark_area", "drivable_area", "ped_crossing", "polygon",
                          "node"}) {
    text.append(json(key).dump()).append(":").append(map.at(key).dump()).append(",");
  }
  text.append(R"("version":"1.2"})");
  const fs::path path = testing::MakeTempDir("nusc-map") / "reordered.json";
  std::ofstream(path) << text;
  ExpectHandMapPolygons(LoadMapExpansion(path));
}

TEST(MapExpansionTest, UnknownVersionIsRejected) {
  json map = HandMap();
  map["version"] = "2.0";
  EXPECT_THROW(LoadMapExpansion(WriteMap(map)), InputError);
}

// Fuzz finding (fuzz/README.md): malformed JSON in a file without "version"
// made the version lookup fail, which was read as "absent", and the next
// lookup used simdjson's abandoned iterator (a null-pointer access, caught by
// UBSan). The first input is the fuzzer's, minimized (-minimize_crash).
TEST(MapExpansionTest, MalformedTopLevelWithoutVersionIsAnInputError) {
  const fs::path dir = testing::MakeTempDir("nusc-map-malformed");
  for (const std::string text :
       {R"({"":[})", R"({"node": []  "polygon": []})", R"({"a": 1 "node": []})",
        R"({"node" []})"}) {
    const fs::path path = dir / "map.json";
    std::ofstream(path) << text;
    try {
      LoadMapExpansion(path);
      ADD_FAILURE() << "accepted " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("map.json"), std::string::npos) << e.what();
    }
  }
}

// Fuzz finding (fuzz/README.md): malformed JSON ("y": 5{3.0) that the
// on-demand reader passes over and meets again when find_field_unordered
// wraps around hit simdjson's SIMDJSON_ASSUME(!error): undefined behaviour
// (UBSan: unreachable). The fuzzer's input, partly minimized.
TEST(MapExpansionTest, MalformedRecordSeenAgainOnWrapAroundIsAnInputError) {
  const fs::path path = testing::MakeTempDir("nusc-map-wrap") / "map.json";
  std::ofstream(path) << R"({
 "version": "1.3",
 "drivablh_area": [
  {
   "token": "agon_tokens": [
    "b8d4d38c452b7c8656efc820d4",
 ],
   "holes": []
  }
 ],
 "node": [
  {
   "token": "4b0a61dc3de55a8224e7f9e186fb7c8352d8",
   "x": 314.5,
   "y": 5{3.0
  },
  {
   "token": "92094906d12c58fd17edb656efc820d69421e1b2b7f38613b33fdc76260",
   "x": 673.0,
   "y": 887.0
  }
 ]
}
)";
  EXPECT_THROW(LoadMapExpansion(path), InputError);
}

// The reader goes through the file once, in order: what follows the
// top-level object, and a file cut short, are errors all the same.
TEST(MapExpansionTest, ContentAfterTheMapOrACutFileIsAnInputError) {
  const std::string text = HandMap().dump();
  ExpectHandMapPolygons(LoadMapExpansion(WriteText(text)));
  for (const std::string& bad : {text + "{}", text + "}", text + " 1", text.substr(0, text.size() - 1),
                                text.substr(0, text.size() / 2)}) {
    try {
      LoadMapExpansion(WriteText(bad));
      ADD_FAILURE() << "accepted " << bad.substr(bad.size() - std::min<std::size_t>(bad.size(), 20));
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("invalid JSON"), std::string::npos) << e.what();
    }
  }
}

// Fields come in any order within a record, and a repeated key counts once,
// the first (as a lookup by name finds it): here a second "token" and a
// second "polygon_token" that names no polygon.
TEST(MapExpansionTest, RecordFieldsInAnyOrderTheFirstOfARepeatedKey) {
  json map = HandMap();
  std::string text = map.dump();
  const std::string record = R"({"polygon_token":"tri","road_segment_token":"","token":"pc0"})";
  const std::string reordered =
      R"({"road_segment_token":"","polygon_token":"tri","token":"pc0","token":"pcX","polygon_token":"nowhere"})";
  const std::size_t at = text.find(record);
  ASSERT_NE(at, std::string::npos) << text;
  text.replace(at, record.size(), reordered);
  const std::vector<scene::MapPolygon> polygons = LoadMapExpansion(WriteText(text));
  ExpectHandMapPolygons(polygons);
  EXPECT_EQ(polygons[3].token, "pc0");
}

TEST(MapExpansionTest, RequestedRecordFieldsAndTokensAreKept) {
  json map = HandMap();
  map["node"].push_back({{"token", "n_a"}, {"x", 0.0}, {"y", 0.0}});
  map["node"].push_back({{"token", "n_b"}, {"x", 5.0}, {"y", 0.0}});
  map["line"] = {{{"token", "line0"}, {"node_tokens", {"n_a", "n_b"}}}};
  map["road_segment"] = {{{"token", "rs_x"}, {"polygon_token", "tri"}, {"is_intersection", true}},
                         {{"token", "rs_y"}, {"polygon_token", "L"}, {"is_intersection", false}}};
  map["stop_line"] = {{{"token", "sl0"}, {"polygon_token", "tri"}, {"stop_line_type", "PED_CROSSING"},
                       {"ped_crossing_tokens", json::array()}}};
  map["lane_divider"] = {{{"token", "ld0"}, {"line_token", "line0"}, {"lane_type", 3}}};
  const MapLayers layers = LoadMapLayers(
      WriteMap(map), {.polygon_layers = {"road_segment", "stop_line"},
                      .line_layers = {"lane_divider"},
                      .record_fields = {"is_intersection", "stop_line_type", "lane_type", "missing"}});
  // The paper's six, then road_segment x2 and stop_line.
  ASSERT_EQ(layers.polygons.size(), 9u);
  EXPECT_EQ(layers.polygons[6].token, "rs_x");
  EXPECT_EQ(layers.polygons[6].fields, (std::vector<RecordField>{{"is_intersection", "true", true}}));
  EXPECT_EQ(layers.polygons[7].fields, (std::vector<RecordField>{{"is_intersection", "false", true}}));
  EXPECT_EQ(layers.polygons[8].fields,
            (std::vector<RecordField>{{"stop_line_type", "PED_CROSSING", false}}));
  EXPECT_TRUE(layers.polygons[0].fields.empty()) << "drivable_area has none of them";
  ASSERT_EQ(layers.lines.size(), 1u);
  EXPECT_EQ(layers.lines[0].token, "ld0");
  EXPECT_TRUE(layers.lines[0].fields.empty()) << "a number is not a filterable value";
  // A record token of the wrong type is an error naming the field.
  map["road_segment"][0]["token"] = 7;
  try {
    LoadMapLayers(WriteMap(map), {.polygon_layers = {"road_segment"}});
    ADD_FAILURE() << "accepted a numeric token";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("token"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("road_segment 0"), std::string::npos) << e.what();
  }
}

TEST(MapExpansionTest, PathFollowsTheDatarootLayout) {
  EXPECT_EQ(MapExpansionPath("/data/nuscenes", "boston-seaport"),
            fs::path("/data/nuscenes/maps/expansion/boston-seaport.json"));
}

}  // namespace
}  // namespace bev::dataset::nuscenes
