#include "records/label_npy.h"

#include <gtest/gtest.h>

#include <string>

#include "core/input_error.h"

namespace bev::records {
namespace {

const GridSpec kGrid{.x_min_m = 0, .z_min_m = 0, .resolution_m = 0.5, .rows = 4, .cols = 3};

Grid<std::uint64_t> Sample() {
  Grid<std::uint64_t> label(kGrid, 0);
  label.at(1, 2) = std::uint64_t{1} << 3;
  label.at(3, 0) = std::uint64_t{1} << 40;  // INVALID of a 40-layer set
  return label;
}

TEST(LabelNpyTest, RoundTripsWithNumpysHeaderLayout) {
  const std::vector<std::uint8_t> bytes = EncodeLabelNpy(Sample(), LabelEncoding::kNpyU64);
  // numpy: magic, version 1.0, a header padded so the data starts at a
  // multiple of 64 bytes (here 128, as numpy.save writes it).
  ASSERT_EQ(bytes.size(), 128u + 12 * 8);
  const std::string header(bytes.begin() + 10, bytes.begin() + 128);
  EXPECT_EQ(header.rfind("{'descr': '<u8', 'fortran_order': False, 'shape': (4, 3), }", 0), 0u)
      << header;
  EXPECT_EQ(bytes[127], '\n');
  EXPECT_EQ(DecodeLabelNpy(bytes, kGrid, 40, "x.npy"), Sample());
}

TEST(LabelNpyTest, OnlyVersionOneZeroIsTaken) {
  std::vector<std::uint8_t> bytes = EncodeLabelNpy(Sample(), LabelEncoding::kNpyU64);
  bytes[7] = 0x7e;  // minor version (the fuzz_label_npy finding)
  try {
    DecodeLabelNpy(bytes, kGrid, 40, "x.npy");
    FAIL() << "a .npy 1.126 header was taken";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("format 1.0"), std::string::npos) << e.what();
  }
}

TEST(LabelNpyTest, BitsAboveInvalidAndWrongShapesAreRefused) {
  const std::vector<std::uint8_t> bytes = EncodeLabelNpy(Sample(), LabelEncoding::kNpyU64);
  EXPECT_THROW(DecodeLabelNpy(bytes, kGrid, 39, "x.npy"), InputError);  // bit 40 > INVALID 39
  const GridSpec other{.x_min_m = 0, .z_min_m = 0, .resolution_m = 0.5, .rows = 3, .cols = 4};
  EXPECT_THROW(DecodeLabelNpy(bytes, other, 40, "x.npy"), InputError);
  EXPECT_THROW(DecodeLabelNpy(std::span(bytes).first(bytes.size() - 1), kGrid, 40, "x.npy"), InputError);
}

}  // namespace
}  // namespace bev::records
