#include "viewer/label_set.h"

#include <gtest/gtest.h>

#include <string>

#include "core/files.h"
#include "core/input_error.h"
#include "imageio/png.h"
#include "records/label_png.h"
#include "records/labels_json.h"
#include "testing/testing.h"

namespace bev::viewer {
namespace {

std::string NuScenesJson() {
  LayerSet layers;
  for (const char* name : {"drivable_area", "ped_crossing", "walkway", "carpark", "car", "truck", "bus",
                           "trailer", "construction_vehicle", "pedestrian", "motorcycle", "bicycle",
                           "traffic_cone", "barrier"})
    layers.layers.push_back({name, {.boxes = {name}}});
  records::LabelSetDescription description{"nuscenes", "v1.0-mini", "bevforge", "0.1.0",
                                           "<token>.png", GridSpec{}, layers,
                                           {"CAM_FRONT"}, {}, std::nullopt};
  return records::LabelSetJson(description);
}

// The message of the InputError `f` throws, or "" when it throws none.
template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(LabelSetJsonTest, ReadsWhatRecordsWrites) {
  const LabelSetInfo info = ParseLabelSetJson(NuScenesJson(), "labels.json");
  EXPECT_EQ(info.dataset, "nuscenes");
  EXPECT_EQ(info.dataset_version, "v1.0-mini");
  EXPECT_EQ(info.grid, GridSpec{});
  ASSERT_EQ(info.num_classes(), 14);
  EXPECT_EQ(info.class_names[4], "car");
  EXPECT_EQ(info.class_names[13], "barrier");
  EXPECT_EQ(info.invalid_bit(), 14);
}

TEST(LabelSetJsonTest, BadFieldsNameFileRecordAndField) {
  std::string text = NuScenesJson();
  const std::string missing_rows = ErrorOf([&] {
    std::string t = text;
    t.replace(t.find("\"rows\""), 6, "\"rowz\"");
    ParseLabelSetJson(t, "/out/labels.json");
  });
  EXPECT_NE(missing_rows.find("/out/labels.json"), std::string::npos) << missing_rows;
  EXPECT_NE(missing_rows.find("rows"), std::string::npos) << missing_rows;
  EXPECT_NE(missing_rows.find("grid"), std::string::npos) << missing_rows;

  const std::string bad_invalid = ErrorOf([&] {
    std::string t = text;
    t.replace(t.find("\"invalid_bit\": 14"), 17, "\"invalid_bit\": 15");
    ParseLabelSetJson(t, "labels.json");
  });
  EXPECT_NE(bad_invalid.find("invalid_bit"), std::string::npos) << bad_invalid;

  const std::string bad_bit = ErrorOf([&] {
    std::string t = text;
    t.replace(t.find("\"bit\": 4"), 8, "\"bit\": 5");
    ParseLabelSetJson(t, "labels.json");
  });
  EXPECT_NE(bad_bit.find("classes[4]"), std::string::npos) << bad_bit;
  EXPECT_NE(ErrorOf([] { ParseLabelSetJson("{not json", "x.json"); }).find("x.json"),
            std::string::npos);
}

TEST(FindLabelSetJsonTest, WalksUpFromArgoverseLayout) {
  const std::filesystem::path out = testing::MakeTempDir("viewer-find");
  WriteFileAtomic(out / "labels.json", NuScenesJson());
  const std::filesystem::path png = out / "train" / "log" / "ring_front_center" / "a.png";
  std::filesystem::create_directories(png.parent_path());
  EXPECT_EQ(FindLabelSetJson(png), std::filesystem::absolute(out / "labels.json"));
  const std::filesystem::path lonely = testing::MakeTempDir("viewer-lonely") / "x.png";
  EXPECT_NE(ErrorOf([&] { FindLabelSetJson(lonely); }).find("x.png"), std::string::npos);
}

class ReadLabelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("viewer-read");
    info_ = ParseLabelSetJson(NuScenesJson(), "labels.json");
  }
  std::filesystem::path dir_;
  LabelSetInfo info_;
};

TEST_F(ReadLabelTest, RoundTripsARecordsLabel) {
  LabelBits label(GridSpec{});
  label.at(3, 4) = (1u << 14) | 1u;
  label.at(195, 199) = 1u << 13;
  records::WriteLabelPng(dir_ / "a.png", label);
  EXPECT_EQ(ReadLabel(dir_ / "a.png", info_), label);
}

TEST_F(ReadLabelTest, ForeignPngsAreInputErrorsNamingTheFile) {
  const std::vector<std::uint8_t> rgb(200 * 196 * 3, 7);
  WriteFileAtomic(dir_ / "rgb.png", imageio::EncodePngRgb8(rgb, 200, 196));
  EXPECT_NE(ErrorOf([&] { ReadLabel(dir_ / "rgb.png", info_); }).find("rgb.png"),
            std::string::npos);

  const std::vector<std::uint16_t> small(100 * 98, 1);
  WriteFileAtomic(dir_ / "small.png", imageio::EncodePng16(small, 100, 98));
  EXPECT_NE(ErrorOf([&] { ReadLabel(dir_ / "small.png", info_); }).find("small.png"),
            std::string::npos);

  std::vector<std::uint8_t> bytes = records::EncodeLabelPng(LabelBits(GridSpec{}));
  bytes.resize(bytes.size() / 2);
  WriteFileAtomic(dir_ / "truncated.png", bytes);
  EXPECT_NE(ErrorOf([&] { ReadLabel(dir_ / "truncated.png", info_); }).find("truncated.png"),
            std::string::npos);

  // 16-bit and the right size, but bit 15 is above nuScenes' INVALID (bit 14).
  LabelBits foreign(GridSpec{});
  foreign.at(7, 9) = 1u << 15;
  records::WriteLabelPng(dir_ / "foreign.png", foreign);
  const std::string message = ErrorOf([&] { ReadLabel(dir_ / "foreign.png", info_); });
  EXPECT_NE(message.find("foreign.png"), std::string::npos) << message;
  EXPECT_NE(message.find("row 7 col 9"), std::string::npos) << message;
}

TEST(ListLabelPngsTest, RecursiveSortedWithoutTempFiles) {
  const std::filesystem::path out = testing::MakeTempDir("viewer-list");
  for (const char* name : {"b.png", "a.png", "train/log/cam/cam_1.png", "notes.txt"})
    WriteFileAtomic(out / name, std::string("x"));
  WriteFileAtomic(out / "c.png.bevtmp.123", std::string("x"));
  const std::vector<std::filesystem::path> labels = ListLabelPngs(out);
  ASSERT_EQ(labels.size(), 3u);
  EXPECT_EQ(labels[0], "a.png");
  EXPECT_EQ(labels[1], "b.png");
  EXPECT_EQ(labels[2].generic_string(), "train/log/cam/cam_1.png");
}

}  // namespace
}  // namespace bev::viewer
