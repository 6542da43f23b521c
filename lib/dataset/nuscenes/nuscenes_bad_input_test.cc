// Bad data must throw InputError naming file, record and field. Each case
// edits a temp copy of the real fixture's tables.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "core/input_error.h"
#include "dataset/nuscenes/lidar.h"
#include "dataset/nuscenes/map_expansion.h"
#include "dataset/nuscenes/sample_builder.h"
#include "dataset/nuscenes/tables.h"
#include "testing/testing.h"

namespace bev::dataset::nuscenes {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// True when `text` contains `part`; reported with both on failure.
::testing::AssertionResult Contains(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" lacks \"" << part << "\"";
}

constexpr char kVersion[] = "v1.0-mini";

// A writable copy of the fixture's table directory (blobs are not copied).
fs::path CopyTables(const fs::path& fixture_root) {
  const fs::path root = testing::MakeTempDir("nusc-bad");
  fs::create_directories(root / kVersion);
  for (const auto& entry : fs::directory_iterator(fixture_root / kVersion)) {
    const fs::path target = root / kVersion / entry.path().filename();
    fs::copy_file(entry.path(), target);
    fs::permissions(target, fs::perms::owner_read | fs::perms::owner_write);
  }
  return root;
}

json ReadTable(const fs::path& root, const std::string& table) {
  std::ifstream in(root / kVersion / (table + ".json"));
  return json::parse(in);
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

void WriteTable(const fs::path& root, const std::string& table, const json& records) {
  WriteText(root / kVersion / (table + ".json"), records.dump(0));
}

// The InputError LoadTables throws (fails the test if none).
InputError LoadError(const fs::path& root) {
  try {
    LoadTables(root, kVersion);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "LoadTables accepted bad input";
  return InputError(root, "no error");
}

TEST(NuScenesBadInputTest, DanglingInstanceTokenNamesFileRecordAndField) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  json anns = ReadTable(root, "sample_annotation");
  anns[3]["instance_token"] = "0123456789abcdef0123456789abcdef";
  WriteTable(root, "sample_annotation", anns);
  const InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "sample_annotation.json");
  EXPECT_EQ(e.field(), "instance_token");
  EXPECT_EQ(e.record(), "3 (token " + anns[3]["token"].get<std::string>() + ")");
  EXPECT_TRUE(Contains(std::string(e.what()), "0123456789abcdef0123456789abcdef"));
  EXPECT_TRUE(Contains(std::string(e.what()), "instance.json"));
}

TEST(NuScenesBadInputTest, DanglingEgoPoseTokenIsFoundAfterTheParallelParse) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  json data = ReadTable(root, "sample_data");
  data[5]["ego_pose_token"] = "ffffffffffffffffffffffffffffffff";
  WriteTable(root, "sample_data", data);
  const InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "sample_data.json");
  EXPECT_EQ(e.field(), "ego_pose_token");
  EXPECT_EQ(e.record(), "5 (token " + data[5]["token"].get<std::string>() + ")");
}

TEST(NuScenesBadInputTest, DanglingPrevTokenInSampleAnnotation) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  json anns = ReadTable(root, "sample_annotation");
  anns[68]["prev"] = "00000000000000000000000000000001";
  WriteTable(root, "sample_annotation", anns);
  const InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "sample_annotation.json");
  EXPECT_EQ(e.field(), "prev");
  EXPECT_TRUE(Contains(e.record(), "68 (token "));
}

TEST(NuScenesBadInputTest, MissingFieldIsNamed) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  json anns = ReadTable(root, "sample_annotation");
  anns[10].erase("num_lidar_pts");
  WriteTable(root, "sample_annotation", anns);
  const InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "sample_annotation.json");
  EXPECT_EQ(e.record(), "10");
  EXPECT_EQ(e.field(), "num_lidar_pts");
  EXPECT_EQ(e.problem(), "missing");
}

TEST(NuScenesBadInputTest, WrongTypeAndBadTokenAreNamed) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  json poses = ReadTable(root, "ego_pose");
  poses[2]["rotation"] = json::array({1.0, 0.0, 0.0});
  WriteTable(root, "ego_pose", poses);
  InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "ego_pose.json");
  EXPECT_EQ(e.record(), "2");
  EXPECT_EQ(e.field(), "rotation");

  const fs::path root2 = CopyTables(fixture);
  json sensors = ReadTable(root2, "sensor");
  sensors[1]["token"] = "not-a-token";
  WriteTable(root2, "sensor", sensors);
  e = LoadError(root2);
  EXPECT_EQ(e.file().filename(), "sensor.json");
  EXPECT_EQ(e.record(), "1");
  EXPECT_EQ(e.field(), "token");
}

TEST(NuScenesBadInputTest, TruncatedOrInvalidTableJson) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  const json data = ReadTable(root, "sample_data");
  const std::string text = data.dump(0);
  WriteText(root / kVersion / "sample_data.json", text.substr(0, text.size() / 2));
  InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "sample_data.json");
  EXPECT_TRUE(Contains(e.problem(), "truncated"));

  // A syntax error inside record 1: `"height": ,`.
  std::string broken = data.dump(0);
  const std::size_t second = broken.find("\"height\":", broken.find("\"height\":") + 1);
  ASSERT_NE(second, std::string::npos);
  broken.replace(second, broken.find(',', second) - second, "\"height\": ");
  WriteText(root / kVersion / "sample_data.json", broken);
  e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "sample_data.json");
  EXPECT_EQ(e.record(), "1");
}

TEST(NuScenesBadInputTest, DuplicateTokenIsRejected) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  json anns = ReadTable(root, "sample_annotation");
  anns.push_back(anns[0]);
  WriteTable(root, "sample_annotation", anns);
  const InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "sample_annotation.json");
  EXPECT_EQ(e.record(), "69 (token " + anns[0]["token"].get<std::string>() + ")");
  EXPECT_TRUE(Contains(e.problem(), "duplicate"));
}

TEST(NuScenesBadInputTest, MissingTableFileIsNamed) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  fs::remove(root / kVersion / "ego_pose.json");
  const InputError e = LoadError(root);
  EXPECT_EQ(e.file().filename(), "ego_pose.json");
}

TEST(NuScenesBadInputTest, TruncatedPcdBinIsCorrupt) {
  const fs::path dir = testing::MakeTempDir("nusc-pcd");
  std::vector<float> values = {1, 2, 3, 40, 0, 4, 5, 6, 50, 1};
  std::string bytes(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
  WriteText(dir / "good.pcd.bin", bytes);
  const PointCloud cloud = ReadPcdBin(dir / "good.pcd.bin");
  ASSERT_EQ(cloud.points.size(), 2u);
  EXPECT_EQ(cloud.points[1], Eigen::Vector3f(4, 5, 6));
  EXPECT_EQ(cloud.intensity[1], 50.0f);

  WriteText(dir / "cut.pcd.bin", bytes.substr(0, 33));
  try {
    ReadPcdBin(dir / "cut.pcd.bin");
    FAIL() << "accepted a truncated .pcd.bin";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file().filename(), "cut.pcd.bin");
    EXPECT_TRUE(Contains(e.problem(), "corrupt/truncated"));
  }
}

TEST(NuScenesBadInputTest, PcdBinPointsReadAcrossPieces) {
  // 40 000 records: more than two of the reader's 16 384-record pieces.
  // Record i = (i, -i, i / 4, intensity i % 256, ring i % 32), exact in float32.
  const fs::path dir = testing::MakeTempDir("nusc-pcd-pieces");
  constexpr int kPoints = 40000;
  std::vector<float> values;
  for (int i = 0; i < kPoints; ++i)
    values.insert(values.end(), {float(i), float(-i), i / 4.0f, float(i % 256), float(i % 32)});
  WriteText(dir / "many.pcd.bin",
            std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  const std::vector<Eigen::Vector3f> points = ReadPcdBinPoints(dir / "many.pcd.bin");
  const PointCloud cloud = ReadPcdBin(dir / "many.pcd.bin");
  ASSERT_EQ(points.size(), std::size_t{kPoints});
  ASSERT_EQ(cloud.points.size(), std::size_t{kPoints});
  for (int i : {0, 16383, 16384, 32767, 32768, kPoints - 1}) {
    EXPECT_EQ(points[i], Eigen::Vector3f(float(i), float(-i), i / 4.0f)) << i;
    EXPECT_EQ(cloud.points[i], points[i]) << i;
    EXPECT_EQ(cloud.intensity[i], float(i % 256)) << i;
  }
  EXPECT_EQ(cloud.points, points);
}

TEST(NuScenesBadInputTest, TruncatedPcdBinFailsBuildSample) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = CopyTables(fixture);
  const Tables tables = LoadTables(root, kVersion);
  const SampleData& lidar = tables.sample_data[tables.SampleDataOf(0, "LIDAR_TOP")];
  const fs::path pcd = root / tables.Filename(lidar);
  fs::create_directories(pcd.parent_path());
  WriteText(pcd, std::string(20 * 10 + 3, '\0'));
  EXPECT_THROW(BuildSample(tables, 0, SampleOptions{}), InputError);
}

TEST(NuScenesBadInputTest, MapThatIsNotJson) {
  const fs::path dir = testing::MakeTempDir("nusc-map");
  WriteText(dir / "broken.json", "this is not { json");
  try {
    LoadMapExpansion(dir / "broken.json");
    FAIL() << "accepted a non-JSON map";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file().filename(), "broken.json");
  }
  EXPECT_THROW(LoadMapExpansion(dir / "absent.json"), InputError);
}

TEST(NuScenesBadInputTest, MapWithMissingNodeNamesPolygonAndNode) {
  const fs::path dir = testing::MakeTempDir("nusc-map");
  const json map = {
      {"version", "1.3"},
      {"node", {{{"token", "n1"}, {"x", 0.0}, {"y", 0.0}}, {{"token", "n2"}, {"x", 1.0}, {"y", 0.0}}}},
      {"polygon", {{{"token", "p1"}, {"exterior_node_tokens", {"n1", "n2", "n9"}}, {"holes", json::array()}}}},
      {"drivable_area", {{{"token", "d1"}, {"polygon_tokens", {"p1"}}}}},
      {"ped_crossing", json::array()},
      {"walkway", json::array()},
      {"carpark_area", json::array()}};
  WriteText(dir / "map.json", map.dump());
  try {
    LoadMapExpansion(dir / "map.json");
    FAIL() << "accepted a polygon with a missing node";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file().filename(), "map.json");
    EXPECT_EQ(e.record(), "polygon 0");
    EXPECT_EQ(e.field(), "exterior_node_tokens");
    EXPECT_TRUE(Contains(e.problem(), "n9"));
  }
}

TEST(NuScenesBadInputTest, MapWithMissingFieldOrLayer) {
  const fs::path dir = testing::MakeTempDir("nusc-map");
  json map = {{"node", json::array()},
              {"polygon", json::array()},
              {"drivable_area", {{{"token", "d1"}}}},
              {"ped_crossing", json::array()},
              {"walkway", json::array()},
              {"carpark_area", json::array()}};
  WriteText(dir / "map.json", map.dump());
  try {
    LoadMapExpansion(dir / "map.json");
    FAIL() << "accepted a drivable_area without polygon_tokens";
  } catch (const InputError& e) {
    EXPECT_EQ(e.record(), "drivable_area 0");
    EXPECT_EQ(e.field(), "polygon_tokens");
  }
  map.erase("walkway");
  map["drivable_area"] = json::array();
  WriteText(dir / "map.json", map.dump());
  try {
    LoadMapExpansion(dir / "map.json");
    FAIL() << "accepted a map without the walkway layer";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "walkway");
  }
}

}  // namespace
}  // namespace bev::dataset::nuscenes
