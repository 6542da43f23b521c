#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "core/files.h"
#include "core/input_error.h"
#include "imageio/png.h"
#include "records/label_reader.h"
#include "testing/testing.h"

namespace bev::records {
namespace {

const char kV2Png16[] = R"({
  "format": "bevforge-labels-v2", "dataset": "argoverse", "semantics": "bevforge",
  "view": {"frame": "lidar", "x_min_m": -10, "x_max_m": 10, "y_min_m": -5, "y_max_m": 5,
           "resolution_m": 0.5, "nx": 40, "ny": 20, "index": "[i, j]"},
  "layers": [{"name": "drivable_area", "bit": 0}, {"name": "vehicle", "bit": 1}],
  "invalid_bit": 2, "encoding": {"kind": "png16", "dtype": "uint16"}, "layout": "<out>/<key>.png"
})";

std::string ErrorOf(const std::string& json) {
  try {
    ParseLabelSetSpec(json, "labels.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(LabelReaderTest, ReadsV2ViewShapeAndCellCentres) {
  const LabelSetSpec spec = ParseLabelSetSpec(kV2Png16, "labels.json");
  EXPECT_EQ(spec.format_version, 2);
  EXPECT_EQ(spec.frame, "lidar");
  EXPECT_EQ(spec.rows, 40);  // nx: i along x
  EXPECT_EQ(spec.cols, 20);
  EXPECT_EQ(spec.file_kind, LabelFileKind::kPng16);
  EXPECT_EQ(spec.invalid_bit, 2);
  // Cell [i, j] centre = (x_min + (i + .5) r, y_min + (j + .5) r).
  EXPECT_DOUBLE_EQ(spec.RowCentreM(0), -9.75);
  EXPECT_DOUBLE_EQ(spec.ColCentreM(19), 4.75);
}

TEST(LabelReaderTest, ReadsV1GridAsDepthRowsAndCameraXColumns) {
  const LabelSetSpec spec = ParseLabelSetSpec(R"({
    "format": "bevforge-labels-v1", "grid": {"x_min_m": -25, "z_min_m": 1, "resolution_m": 0.25,
    "rows": 196, "cols": 200}, "classes": [{"name": "a", "bit": 0}], "invalid_bit": 1})",
                                              "labels.json");
  EXPECT_EQ(spec.frame, "camera");
  EXPECT_DOUBLE_EQ(spec.RowCentreM(0), 1.125);
  EXPECT_DOUBLE_EQ(spec.ColCentreM(0), -24.875);
  EXPECT_EQ(spec.word_bytes, 2);
}

TEST(LabelReaderTest, RejectsUnknownFormatsLayerOrderAndEncodings) {
  EXPECT_NE(ErrorOf(R"({"format": "bevforge-labels-v9"})").find("unknown format"), std::string::npos);
  std::string json = kV2Png16;
  json.replace(json.find("\"bit\": 1"), 8, "\"bit\": 3");
  EXPECT_NE(ErrorOf(json).find("bit order"), std::string::npos);
  json = kV2Png16;
  json.replace(json.find("png16"), 5, "jpeg2");
  EXPECT_NE(ErrorOf(json).find("encoding"), std::string::npos);
}

TEST(LabelReaderTest, KeysOfBothPngLayouts) {
  EXPECT_EQ(LabelKeyOfPath("3f1e.png"), "3f1e");
  EXPECT_EQ(LabelKeyOfPath("train1/log_a/ring_front_center/ring_front_center_315.png"),
            "log_a_ring_front_center_315");
  EXPECT_EQ(LabelKeyOfPath("a/b.png"), "");
  EXPECT_EQ(LabelKeyOfPath("k.drivable_area.png"), "");
}

TEST(LabelReaderTest, DecodesPng16AndNpyAndRejectsBitsAboveInvalid) {
  const LabelSetSpec spec = ParseLabelSetSpec(kV2Png16, "labels.json");
  std::vector<std::uint16_t> pixels(spec.num_cells(), 0);
  pixels[21] = 0b101;  // [1, 1]: drivable_area + INVALID
  std::vector<std::uint64_t> cells;
  DecodeLabel(imageio::EncodePng16(pixels, spec.cols, spec.rows), spec, "k.png", &cells);
  ASSERT_EQ(cells.size(), spec.num_cells());
  EXPECT_EQ(cells[21], 0b101u);
  EXPECT_EQ(cells[0], 0u);
  pixels[3] = 0b1000;
  EXPECT_THROW(DecodeLabel(imageio::EncodePng16(pixels, spec.cols, spec.rows), spec, "k.png", &cells),
               InputError);
  // The same spec as npy <u4 (a uint32 label) of shape (nx, ny).
  LabelSetSpec npy = spec;
  npy.file_kind = LabelFileKind::kNpy;
  npy.word_bytes = 4;
  std::string dict = "{'descr': '<u4', 'fortran_order': False, 'shape': (40, 20), }";
  while ((10 + dict.size() + 1) % 64) dict += ' ';
  dict += '\n';
  std::string bytes = std::string("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(dict.size() & 0xff);
  bytes += static_cast<char>(dict.size() >> 8);
  bytes += dict;
  std::vector<std::uint32_t> words(npy.num_cells(), 0);
  words[799] = 0b110;
  bytes.append(reinterpret_cast<const char*>(words.data()), words.size() * 4);
  DecodeLabel(std::vector<std::uint8_t>(bytes.begin(), bytes.end()), npy, "k.npy", &cells);
  EXPECT_EQ(cells[799], 0b110u);
  // Truncated data names the file.
  bytes.resize(bytes.size() - 4);
  try {
    DecodeLabel(std::vector<std::uint8_t>(bytes.begin(), bytes.end()), npy, "k.npy", &cells);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("k.npy"), std::string::npos);
  }
}

TEST(LabelReaderTest, ListsTheArgoversePngLayoutByKey) {
  const std::filesystem::path dir = testing::MakeTempDir("label_reader");
  const LabelSetSpec spec = ParseLabelSetSpec(kV2Png16, "labels.json");
  const std::vector<std::uint8_t> png =
      imageio::EncodePng16(std::vector<std::uint16_t>(spec.num_cells(), 0), spec.cols, spec.rows);
  WriteFileAtomic(dir / "val" / "log2" / "ring_rear_left" / "ring_rear_left_7.png", png);
  WriteFileAtomic(dir / "train1" / "log1" / "ring_front_center" / "ring_front_center_5.png", png);
  WriteFileAtomic(dir / "shards" / "ignored.png", png);
  WriteFileAtomic(dir / ".staging" / "ignored.png", png);
  const LabelListing listing = ListLabels(dir, spec);
  ASSERT_EQ(listing.labels.size(), 2u);
  EXPECT_FALSE(listing.from_shards);
  EXPECT_EQ(listing.labels[0].key, "log1_ring_front_center_5");
  EXPECT_EQ(listing.labels[1].key, "log2_ring_rear_left_7");
}

}  // namespace
}  // namespace bev::records
