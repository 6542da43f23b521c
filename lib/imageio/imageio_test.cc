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
