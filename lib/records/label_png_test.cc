#include "records/label_png.h"

#include <gtest/gtest.h>

#include <fstream>

#include "core/input_error.h"
#include "imageio/png.h"
#include "testing/testing.h"

namespace bev::records {
namespace {

TEST(LabelPngTest, RoundTripKeepsBitsAndOrientation) {
  const GridSpec grid;
  LabelBits label(grid);
  label.at(0, 0) = 1 << 0;              // nearest row, leftmost column
  label.at(195, 199) = (1 << 4) | (1 << 14);
  const std::filesystem::path path = testing::MakeTempDir("labelpng") / "a.png";
  WriteLabelPng(path, label);
  const imageio::Image raw = imageio::ReadPng(path);
  ASSERT_EQ(raw.width, 200);
  ASSERT_EQ(raw.height, 196);
  EXPECT_EQ(raw.samples[0], 1);                    // PNG row 0 = nearest depth
  EXPECT_EQ(raw.samples[195 * 200 + 199], 16400);  // 2^4 + 2^14
  EXPECT_EQ(ReadLabelPng(path, grid), label);
  EXPECT_TRUE(IsCompleteLabelPng(path, grid));
}

TEST(LabelPngTest, TruncatedOrForeignFilesAreNotComplete) {
  const GridSpec grid;
  const std::filesystem::path dir = testing::MakeTempDir("labelpng");
  const std::vector<std::uint8_t> bytes = EncodeLabelPng(LabelBits(grid));
  {
    std::ofstream out(dir / "half.png", std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), bytes.size() / 2);
  }
  EXPECT_FALSE(IsCompleteLabelPng(dir / "half.png", grid));
  EXPECT_FALSE(IsCompleteLabelPng(dir / "missing.png", grid));
  // The grid's size, so the format is what is wrong (the size is checked first).
  const std::vector<std::uint8_t> rgb(static_cast<std::size_t>(grid.cols) * grid.rows * 3, 9);
  {
    const auto png = imageio::EncodePngRgb8(rgb, grid.cols, grid.rows);
    std::ofstream out(dir / "rgb.png", std::ios::binary);
    out.write(reinterpret_cast<const char*>(png.data()), png.size());
  }
  try {
    ReadLabelPng(dir / "rgb.png", grid);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("8-bit with 3 channel"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace bev::records

#include <nlohmann/json.hpp>

#include "records/labels_json.h"

namespace bev::records {
namespace {

TEST(LabelsJsonTest, DescribesGridClassesAndBits) {
  LabelSetDescription d;
  d.dataset = "nuscenes";
  d.dataset_version = "v1.0-mini";
  d.semantics = "roddick";
  for (const char* name : {"drivable_area", "ped_crossing", "walkway", "carpark", "car", "truck", "bus",
                           "trailer", "construction_vehicle", "pedestrian", "motorcycle", "bicycle",
                           "traffic_cone", "barrier"})
    d.layers.layers.push_back({name, {.boxes = {name}}});
  d.cameras = {"CAM_FRONT"};
  const nlohmann::json j = nlohmann::json::parse(LabelSetJson(d));
  EXPECT_EQ(j["grid"]["rows"], 196);
  EXPECT_EQ(j["grid"]["cols"], 200);
  EXPECT_DOUBLE_EQ(j["grid"]["z_max_m"].get<double>(), 50.0);
  EXPECT_EQ(j["classes"].size(), 14u);
  EXPECT_EQ(j["classes"][13]["name"], "barrier");
  EXPECT_EQ(j["classes"][13]["bit"], 13);
  EXPECT_EQ(j["invalid_bit"], 14);
  EXPECT_EQ(j["semantics"], "roddick");
  EXPECT_EQ(j["format"], "bevforge-labels-v1");
}

TEST(LabelsJsonTest, V2DescribesTheViewLayersAndEncoding) {
  LabelSetDescription d;
  d.dataset = "nuscenes";
  for (int k = 0; k < 20; ++k) d.layers.layers.push_back({"l" + std::to_string(k), {.boxes = {"x"}}});
  d.view = LabelSetDescription::View{.preset = "custom",
                                     .frame = geom::ViewFrame::kEgo,
                                     .ground = geom::GroundGrid{-30, 30, -15, 15, 0.15}};
  const nlohmann::json j = nlohmann::json::parse(LabelSetJson(d));
  EXPECT_EQ(j["format"], "bevforge-labels-v2");
  EXPECT_EQ(j["view"]["frame"], "ego");
  EXPECT_EQ(j["view"]["nx"], 400);  // 60 m / 0.15 m
  EXPECT_EQ(j["view"]["ny"], 200);  // 30 m / 0.15 m
  EXPECT_EQ(j["layers"].size(), 20u);
  EXPECT_EQ(j["layers"][19]["bit"], 19);
  EXPECT_EQ(j["invalid_bit"], 20);
  // 21 bits do not fit the 16-bit PNG: uint32 .npy.
  EXPECT_EQ(j["encoding"]["kind"], "npy");
  EXPECT_EQ(j["encoding"]["dtype"], "uint32");
  EXPECT_FALSE(j.contains("grid"));
}

TEST(LabelEncodingTest, SmallestThatHoldsTheLayersAndInvalid) {
  EXPECT_EQ(EncodingFor(14), LabelEncoding::kPng16);
  EXPECT_EQ(EncodingFor(15), LabelEncoding::kPng16);
  EXPECT_EQ(EncodingFor(16), LabelEncoding::kNpyU32);
  EXPECT_EQ(EncodingFor(31), LabelEncoding::kNpyU32);
  EXPECT_EQ(EncodingFor(32), LabelEncoding::kNpyU64);
}

}  // namespace
}  // namespace bev::records
