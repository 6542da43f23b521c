#include "viewer/label_set.h"

#include <gtest/gtest.h>

#include <string>

#include "core/files.h"
#include "core/input_error.h"
#include "imageio/png.h"
#include "records/label_npy.h"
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
  EXPECT_EQ(ReadLabel(dir_ / "a.png", info_), WidenLabel(label));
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

// A v2 labels.json as records writes it: an ego (or lidar) grid and `n` layers,
// layer 0 from boxes, the rest from map polygons.
std::string GroundJson(int n, geom::ViewFrame frame = geom::ViewFrame::kEgo) {
  LayerSet layers;
  layers.name = "test";
  layers.layers.push_back({"vehicle", {.boxes = {"vehicle.*"}}});
  for (int k = 1; k < n; ++k)
    layers.layers.push_back({"map" + std::to_string(k), {.map_polygons = {"drivable_area"}}});
  records::LabelSetDescription description{"nuscenes", "v1.0-mini", "bevforge", "0.1.0",
                                           "<out>/<sample token>.png", GridSpec{}, layers,
                                           {"CAM_FRONT"}, {}, std::nullopt};
  records::LabelSetDescription::View view;
  view.preset = "custom";
  view.frame = frame;
  view.ground = geom::GroundGrid{-10.0, 30.0, -20.0, 20.0, 0.5};  // 80 x 80 cells
  description.view = view;
  return records::LabelSetJson(description);
}

TEST(LabelSetJsonV2Test, ReadsAnEgoViewAndItsLayers) {
  const LabelSetInfo info = ParseLabelSetJson(GroundJson(6), "labels.json");
  EXPECT_EQ(info.format_version, 2);
  EXPECT_EQ(info.frame, LabelFrame::kEgo);
  // Row = i along x from -10 m, col = j along y from -20 m.
  EXPECT_EQ(info.grid, (GridSpec{-20.0, -10.0, 0.5, 80, 80}));
  EXPECT_EQ(info.file_kind, LabelFileKind::kPng16);
  EXPECT_STREQ(info.extension(), ".png");
  ASSERT_EQ(info.num_classes(), 6);
  EXPECT_EQ(info.class_names[0], "vehicle");
  EXPECT_EQ(info.invalid_bit(), 6);
  EXPECT_EQ(info.object_layer, (std::vector<bool>{true, false, false, false, false, false}));
  EXPECT_EQ(ParseLabelSetJson(GroundJson(3, geom::ViewFrame::kLidar), "l.json").frame,
            LabelFrame::kLidar);
}

TEST(LabelSetJsonV2Test, TwentyLayersAreUint32Npy) {
  const LabelSetInfo info = ParseLabelSetJson(GroundJson(20), "labels.json");
  EXPECT_EQ(info.file_kind, LabelFileKind::kNpy);
  EXPECT_EQ(info.dtype, "uint32");
  EXPECT_STREQ(info.extension(), ".npy");
  EXPECT_EQ(info.invalid_bit(), 20);
}

TEST(LabelSetJsonV2Test, BadFieldsNameFileRecordAndField) {
  auto edited = [](std::string text, const std::string& from, const std::string& to) {
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return text.replace(at, from.size(), to);
  };
  const std::string newer = ErrorOf([&] {
    ParseLabelSetJson(edited(GroundJson(6), "bevforge-labels-v2", "bevforge-labels-v3"),
                      "/o/labels.json");
  });
  EXPECT_NE(newer.find("/o/labels.json"), std::string::npos) << newer;
  EXPECT_NE(newer.find("bevforge-labels-v3"), std::string::npos) << newer;
  const std::string nx = ErrorOf([&] {
    ParseLabelSetJson(edited(GroundJson(6), "\"nx\": 80", "\"nx\": 81"), "labels.json");
  });
  EXPECT_NE(nx.find("view"), std::string::npos) << nx;
  EXPECT_NE(nx.find("nx"), std::string::npos) << nx;
  // 20 layers + INVALID do not fit a 16-bit PNG.
  std::string small = edited(GroundJson(20), "\"kind\": \"npy\"", "\"kind\": \"png16\"");
  small = edited(small, "\"dtype\": \"uint32\"", "\"dtype\": \"uint16\"");
  const std::string too_small = ErrorOf([&] { ParseLabelSetJson(small, "labels.json"); });
  EXPECT_NE(too_small.find("encoding"), std::string::npos) << too_small;
  const std::string frame = ErrorOf([&] {
    ParseLabelSetJson(edited(GroundJson(6), "\"frame\": \"ego\"", "\"frame\": \"sky\""),
                      "labels.json");
  });
  EXPECT_NE(frame.find("frame"), std::string::npos) << frame;
}

TEST(ReadLabelV2Test, NpyLabelsKeepBitsAboveSixteen) {
  const std::filesystem::path dir = testing::MakeTempDir("viewer-npy");
  const LabelSetInfo info = ParseLabelSetJson(GroundJson(20), "labels.json");
  Grid<std::uint64_t> label(info.grid);
  label.at(3, 70) = (std::uint64_t{1} << 19) | 1;
  label.at(79, 0) = std::uint64_t{1} << 20;  // INVALID
  WriteFileAtomic(dir / "a.npy", records::EncodeLabelNpy(label, records::LabelEncoding::kNpyU32));
  const Label read = ReadLabel(dir / "a.npy", info);
  EXPECT_EQ(read.at(3, 70), (std::uint64_t{1} << 19) | 1);
  EXPECT_EQ(read.at(79, 0), std::uint64_t{1} << 20);
  EXPECT_EQ(read.at(0, 0), 0u);
  // A PNG where labels.json says npy, and a .npy of another size, are refused by name.
  records::WriteLabelPng(dir / "b.png", LabelBits(info.grid));
  EXPECT_NE(ErrorOf([&] { ReadLabel(dir / "b.png", info); }).find("b.png"), std::string::npos);
  Grid<std::uint64_t> small(GridSpec{0, 0, 1, 4, 4});
  WriteFileAtomic(dir / "c.npy", records::EncodeLabelNpy(small, records::LabelEncoding::kNpyU32));
  EXPECT_NE(ErrorOf([&] { ReadLabel(dir / "c.npy", info); }).find("c.npy"), std::string::npos);
  WriteFileAtomic(dir / "d.npy.bevtmp.1", std::string("x"));
  EXPECT_EQ(ListLabelFiles(dir, ".npy"),
            (std::vector<std::filesystem::path>{"a.npy", "c.npy"}));
}

}  // namespace
}  // namespace bev::viewer
