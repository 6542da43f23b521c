#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "fuse/log_odds.h"
#include "fusemap/cog_writer.h"
#include "fusemap/map_crs.h"
#include "fusemap/prediction_inputs.h"
#include "core/npy.h"
#include "core/input_error.h"
#include "testing/testing.h"

namespace bev::fusemap {
namespace {

namespace fs = std::filesystem;

TEST(MapCrs, NuScenesLocationsSitOnTheDevkitOrigins) {
  // views-and-layers.md, "Geodetic origins".
  const MapCrs boston = CrsFor("nuscenes", "boston-seaport");
  EXPECT_TRUE(boston.geodetic);
  EXPECT_EQ(boston.origin_lat_deg, 42.336849169438615);
  EXPECT_EQ(boston.origin_lon_deg, -71.05785369873047);
  EXPECT_NE(boston.proj.find("+proj=tmerc"), std::string::npos);
  EXPECT_NE(boston.proj.find("+k=1 +x_0=0 +y_0=0"), std::string::npos);
  EXPECT_EQ(CrsFor("nuscenes", "singapore-queenstown").origin_lon_deg, 103.76741409301758);
  EXPECT_THROW(CrsFor("nuscenes", "atlantis"), std::invalid_argument);
  EXPECT_THROW(CrsFor("nuscenes", ""), std::invalid_argument);
}

TEST(MapCrs, ArgoverseCitiesGetALocalCrs) {
  const MapCrs pit = CrsFor("argoverse", "PIT");
  EXPECT_FALSE(pit.geodetic);
  EXPECT_TRUE(pit.proj.empty());
  EXPECT_NE(pit.wkt.find("argoverse PIT city frame"), std::string::npos);
}

TEST(CogWriter, WritesWhatTheBlockHoldsAndReadsItBack) {
  const fs::path dir = testing::MakeTempDir("fusemap_cog");
  fuse::MapGrid grid;
  grid.x_min_m = 10;
  grid.y_max_m = 20;
  grid.resolution_m = 1;
  grid.width = 3;
  grid.height = 2;
  fuse::FusionParams params;  // prior 0.5, hit 0.7, miss 0.3
  // A 1 x 2 label over map cells (0, 0) and (0, 1): world x in [10, 12), y in [19, 20).
  fuse::LabelFootprint f;
  f.rows = 1;
  f.cols = 2;
  f.resolution_m = 1;
  f.world_from_label.linear << 0, 1, -1, 0;  // label u -> world -y, v -> world +x
  f.world_from_label.translation << 10, 20;
  const std::vector<std::uint64_t> cells = {1, 0};  // hit at (0, 0), miss at (0, 1)
  const std::vector<int> bits = {0};
  fuse::LabelEvidence e;
  fuse::BinaryEvidence(cells, bits, 1, params, &e);
  fuse::LogOddsBlock block(grid, 0, 0, 2, 3, 1, params);
  block.Add(f, e);
  block.Add(f, e);

  CogSpec spec;
  spec.grid = grid;
  spec.crs_wkt = CrsFor("nuscenes", "boston-seaport").wkt;
  spec.layer_names = {"drivable_area"};
  spec.layer_bits = {0};
  spec.metadata = {{"BEVFORGE_LOCATION", "boston-seaport"}};
  const fs::path tif = dir / "m.tif";
  {
    CogWriter writer(tif, spec);
    writer.WriteBlock(block);
    writer.Finish();
  }
  const FusedMap map = ReadFusedMap(tif);
  EXPECT_EQ(map.grid.width, 3);
  EXPECT_EQ(map.grid.height, 2);
  EXPECT_DOUBLE_EQ(map.grid.x_min_m, 10);
  EXPECT_DOUBLE_EQ(map.grid.y_max_m, 20);
  ASSERT_EQ(map.layer_names, std::vector<std::string>{"drivable_area"});
  EXPECT_EQ(map.Metadata("BEVFORGE_LOCATION"), "boston-seaport");
  // Two hits: 49 / 58; two misses: 9 / 58; unobserved: the prior.
  EXPECT_NEAR(map.probability[0][0], 49.0 / 58.0, 1e-6);
  EXPECT_NEAR(map.probability[0][1], 9.0 / 58.0, 1e-6);
  for (int c : {2, 3, 4, 5}) EXPECT_FLOAT_EQ(map.probability[0][c], 0.5f);
  EXPECT_EQ(map.count, (std::vector<float>{2, 2, 0, 0, 0, 0}));
  // Only the final name is left.
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) files.push_back(entry.path().filename());
  EXPECT_EQ(files, std::vector<fs::path>{"m.tif"});
}

TEST(CogWriter, AbandonedLeavesNothing) {
  const fs::path dir = testing::MakeTempDir("fusemap_abandon");
  CogSpec spec;
  spec.grid.width = spec.grid.height = 4;
  spec.grid.resolution_m = 1;
  spec.crs_wkt = CrsFor("argoverse", "MIA").wkt;
  spec.layer_names = {"a"};
  spec.layer_bits = {0};
  { CogWriter writer(dir / "m.tif", spec); }
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(ReadFusedMap, RefusesAFileThatIsNotOne) {
  const fs::path dir = testing::MakeTempDir("fusemap_bad");
  std::FILE* f = std::fopen((dir / "x.tif").c_str(), "w");
  std::fputs("not a tiff", f);
  std::fclose(f);
  EXPECT_THROW(ReadFusedMap(dir / "x.tif"), InputError);
}

// A 2 x 3 label set of one layer, and <dir>/k.npy of float scores.
records::LabelSetSpec OneLayerSpec() {
  records::LabelSetSpec spec;
  spec.format_version = 2;
  spec.frame = "ego";
  spec.rows = 2;
  spec.cols = 3;
  spec.resolution_m = 1;
  spec.layer_names = {"a"};
  spec.invalid_bit = 1;
  return spec;
}

fs::path ScoresNpy(const std::string& prefix, const std::string& descr, const std::vector<float>& scores,
                   std::size_t trailing_bytes = 0) {
  const fs::path dir = testing::MakeTempDir(prefix);
  const std::size_t shape[] = {1, 2, 3};
  std::vector<std::uint8_t> bytes = EncodeNpyHeader(descr, shape);
  const auto* data = reinterpret_cast<const std::uint8_t*>(scores.data());
  bytes.insert(bytes.end(), data, data + 4 * scores.size());
  bytes.resize(bytes.size() + trailing_bytes, 0);
  std::FILE* f = std::fopen((dir / "k.npy").c_str(), "wb");
  std::fwrite(bytes.data(), 1, bytes.size(), f);
  std::fclose(f);
  return dir;
}

// fuse_inputs found both (fuse's reader against eval's on the same file):
// fuse refused the '=' spelling of little-endian floats that eval takes, and
// took data beyond the shape that eval refuses.
TEST(PredictionReader, TakesTheFloatScoresEvalTakes) {
  const std::vector<float> scores = {0.0f, 0.25f, 0.5f, 0.75f, 1.0f, 0.125f};
  const std::vector<int> layer = {0};
  std::vector<float> out;
  PredictionReader native(ScoresNpy("fusemap_pred_native", "=f4", scores), OneLayerSpec());
  native.Scores("k", layer, &out);
  EXPECT_EQ(out, scores);
  PredictionReader longer(ScoresNpy("fusemap_pred_trailing", "<f4", scores, 4), OneLayerSpec());
  try {
    longer.Scores("k", layer, &out);
    FAIL() << "data beyond the shape was taken";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("k.npy"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not match the shape"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace bev::fusemap
