#include <gtest/gtest.h>

#include "core/input_error.h"
#include "imageio/jpeg.h"
#include "imageio/png.h"

namespace bev::imageio {
namespace {

TEST(PngTest, Sixteen_BitRoundTripKeepsEveryValue) {
  const int width = 7, height = 3;
  std::vector<std::uint16_t> pixels(width * height);
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<std::uint16_t>(i * 3119);
  const Image image = DecodePng(EncodePng16(pixels, width, height), "mem");
  EXPECT_EQ(image.width, width);
  EXPECT_EQ(image.height, height);
  EXPECT_EQ(image.channels, 1);
  EXPECT_EQ(image.bit_depth, 16);
  EXPECT_EQ(image.samples, pixels);
}

TEST(PngTest, EncodingIsDeterministic) {
  std::vector<std::uint16_t> pixels(200 * 196, 0);
  pixels[1234] = 1 << 14;
  EXPECT_EQ(EncodePng16(pixels, 200, 196), EncodePng16(pixels, 200, 196));
}

TEST(PngTest, GarbageIsAnInputErrorNamingTheSource) {
  const std::vector<std::uint8_t> bytes = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  EXPECT_THROW(DecodePng(bytes, "garbage.png"), InputError);
  std::vector<std::uint16_t> pixels(16, 7);
  std::vector<std::uint8_t> truncated = EncodePng16(pixels, 4, 4);
  truncated.resize(truncated.size() / 2);
  try {
    DecodePng(truncated, "half.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("half.png"), std::string::npos);
  }
}

// A ~100-byte PNG whose header claims `width` x `height` 16-bit grey pixels.
std::vector<std::uint8_t> PngClaiming(int width, int height) {
  // Encode a 1x1 image, then patch IHDR's size (and its CRC is not checked
  // before png_read_info returns... it is: so recompute it).
  std::vector<std::uint8_t> png = EncodePng16(std::vector<std::uint16_t>(1, 0), 1, 1);
  auto put32 = [&](std::size_t at, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) png[at + i] = static_cast<std::uint8_t>(v >> (24 - 8 * i));
  };
  put32(16, static_cast<std::uint32_t>(width));
  put32(20, static_cast<std::uint32_t>(height));
  // CRC-32 over the chunk type and data (bytes 12..28), bitwise.
  std::uint32_t crc = 0xffffffffu;
  for (std::size_t i = 12; i < 29; ++i) {
    crc ^= png[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  put32(29, ~crc);
  return png;
}

TEST(PngTest, DeclaredSizeIsBoundedBeforeAllocating) {
  // 40000 x 40000 x 16 bit would be 3.2 GB of rows: refused from the header.
  const std::vector<std::uint8_t> bomb = PngClaiming(40000, 40000);
  ASSERT_LT(bomb.size(), 200u);
  try {
    DecodePng(bomb, "bomb.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("40000x40000"), std::string::npos) << e.what();
  }
  // An expected size is checked from the header too.
  try {
    DecodePng(PngClaiming(300, 100), "wide.png", {200, 196});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("expected 200x196"), std::string::npos) << e.what();
  }
}

TEST(JpegTest, HeaderReportsDeclaredSize) {
  const int width = 160, height = 90;
  std::vector<std::uint8_t> rgb(width * height * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<std::uint8_t>(i % 251);
  const std::vector<std::uint8_t> jpeg = EncodeJpegRgb(rgb, width, height);
  const JpegInfo info = ReadJpegInfo(jpeg, "mem");
  EXPECT_EQ(info.width, width);
  EXPECT_EQ(info.height, height);
  EXPECT_EQ(info.components, 3);
  JpegInfo decoded_info;
  EXPECT_EQ(DecodeJpegRgb(jpeg, "mem", &decoded_info).size(), rgb.size());
  EXPECT_THROW(ReadJpegInfo(std::vector<std::uint8_t>{0, 1, 2, 3}, "x.jpg"), InputError);
}

}  // namespace
}  // namespace bev::imageio
