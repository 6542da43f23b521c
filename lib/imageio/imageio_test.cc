#include <gtest/gtest.h>
#include <png.h>
#include <zlib.h>

#include <random>
#include <stdexcept>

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

// A greyscale PNG written by libpng itself with the given row filters
// (PNG_FILTER_* flags; several = libpng's adaptive choice per row), so the
// fast path is checked against another encoder's choices.
std::vector<std::uint8_t> LibpngGrey(const std::vector<std::uint16_t>& pixels, int width, int height,
                                     int bit_depth, int filters, bool text_chunk = false,
                                     int zlib_level = -1, int zlib_strategy = -1) {
  std::vector<std::uint8_t> out;
  png_structp png = png_create_write_struct(
      PNG_LIBPNG_VER_STRING, nullptr, [](png_structp, png_const_charp m) { throw std::runtime_error(m); },
      nullptr);
  png_infop info = png_create_info_struct(png);
  png_set_write_fn(
      png, &out,
      [](png_structp p, png_bytep data, png_size_t n) {
        auto* o = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(p));
        o->insert(o->end(), data, data + n);
      },
      nullptr);
  png_set_filter(png, 0, filters);
  if (zlib_level >= 0) png_set_compression_level(png, zlib_level);
  if (zlib_strategy >= 0) png_set_compression_strategy(png, zlib_strategy);
  png_set_IHDR(png, info, width, height, bit_depth, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  if (text_chunk) {
    png_text text{};
    text.compression = PNG_TEXT_COMPRESSION_NONE;
    text.key = const_cast<char*>("Comment");
    text.text = const_cast<char*>("written by a test");
    png_set_text(png, info, &text, 1);
  }
  png_write_info(png, info);
  const int bytes_per_sample = bit_depth / 8;
  std::vector<std::uint8_t> row(static_cast<std::size_t>(width) * bytes_per_sample);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const std::uint16_t v = pixels[y * width + x];
      if (bit_depth == 16) {
        row[2 * x] = static_cast<std::uint8_t>(v >> 8);
        row[2 * x + 1] = static_cast<std::uint8_t>(v & 0xff);
      } else {
        row[x] = static_cast<std::uint8_t>(v);
      }
    }
    png_write_row(png, row.data());
  }
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return out;
}

// Smooth ramps plus noise: every filter predicts something different.
std::vector<std::uint16_t> Scores(int width, int height, int seed, int max_value) {
  std::mt19937 rng(seed);
  std::vector<std::uint16_t> v(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      v[y * width + x] = static_cast<std::uint16_t>(((x * 7 + y * 3 + seed * 11) % 97) * (max_value / 128) +
                                                    rng() % (max_value / 8 + 1));
  return v;
}

constexpr int kEveryFilter[] = {PNG_FILTER_NONE, PNG_FILTER_SUB, PNG_FILTER_UP, PNG_FILTER_AVG,
                                PNG_FILTER_PAETH, PNG_ALL_FILTERS};

// EncodePng16 writes its PNG without libpng (whose per-image zlib set-up cost
// more than a label's compression); its bytes must stay libpng's, so labels
// written before and after compare equal byte for byte.
TEST(PngTest, SixteenBitEncodingIsLibpngsUpFilterRleBytes) {
  struct Case {
    int width, height, seed, max_value;
  };
  // Tiny images (libpng narrows the zlib window), a label, tall and wide
  // strips, flat and noisy content: noise compresses to many 8 KB IDATs.
  const Case cases[] = {{1, 1, 1, 0},     {4, 4, 2, 65535},   {3, 500, 3, 255},  {500, 3, 4, 65535},
                        {200, 196, 5, 0}, {200, 196, 6, 15}, {400, 200, 7, 65535}, {61, 67, 8, 1023}};
  for (const Case& c : cases) {
    const std::vector<std::uint16_t> pixels =
        c.max_value == 0 ? std::vector<std::uint16_t>(std::size_t(c.width) * c.height, 0)
                         : Scores(c.width, c.height, c.seed, c.max_value);
    const std::vector<std::uint8_t> ours = EncodePng16(pixels, c.width, c.height);
    const std::vector<std::uint8_t> libpng =
        LibpngGrey(pixels, c.width, c.height, 16, PNG_FILTER_UP, false, 6, Z_RLE);
    EXPECT_EQ(ours, libpng) << c.width << "x" << c.height << " max " << c.max_value;
    EXPECT_EQ(DecodePng(ours, "ours").samples, pixels);
  }
  EXPECT_THROW(EncodePng16(std::vector<std::uint16_t>(5), 2, 2), std::invalid_argument);
}

TEST(PngTest, PlainGreyscaleOfEveryFilterDecodesToItsPixels) {
  for (int bit_depth : {8, 16})
    for (int filters : kEveryFilter)
      for (auto [width, height] : {std::pair{37, 5}, std::pair{200, 196}, std::pair{1, 1}}) {
        const std::vector<std::uint16_t> pixels = Scores(width, height, filters, bit_depth == 8 ? 255 : 65535);
        const std::vector<std::uint8_t> png = LibpngGrey(pixels, width, height, bit_depth, filters);
        std::vector<std::uint8_t> filtered;
        EXPECT_TRUE(InflatePlainGreyPng(png, width, height, bit_depth, &filtered));
        const Image image = DecodePng(png, "mem");
        EXPECT_EQ(image.bit_depth, bit_depth);
        EXPECT_EQ(image.samples, pixels) << "bit depth " << bit_depth << ", filters " << filters << ", "
                                         << width << "x" << height;
      }
}

TEST(PngTest, InterleavedUnfilterPutsImageKInLaneK) {
  for (const int height : {9, 8, 1}) {
  const int width = 45;  // not a multiple of 16 wide
  for (int count : {1, 14, 16}) {
    std::vector<std::vector<std::uint16_t>> pixels;
    std::vector<std::vector<std::uint8_t>> filtered(count);
    std::vector<const std::uint8_t*> planes;
    for (int k = 0; k < count; ++k) {
      pixels.push_back(Scores(width, height, 100 + k, 255));
      // Each image with other filters, so lanes of one row differ.
      const std::vector<std::uint8_t> png =
          LibpngGrey(pixels[k], width, height, 8, kEveryFilter[k % std::size(kEveryFilter)]);
      ASSERT_TRUE(InflatePlainGreyPng(png, width, height, 8, &filtered[k]));
      planes.push_back(filtered[k].data());
    }
    const std::size_t stride = 32;
    std::vector<std::uint8_t> out(static_cast<std::size_t>(width) * height * stride, 0xAB);
    UnfilterGrey8Interleaved(planes, width, height, out.data(), stride);
    for (int i = 0; i < width * height; ++i) {
      for (int k = 0; k < 16; ++k)
        ASSERT_EQ(out[i * stride + k], k < count ? pixels[k][i] : 0) << "cell " << i << " lane " << k;
      for (std::size_t k = 16; k < stride; ++k) ASSERT_EQ(out[i * stride + k], 0xAB);  // untouched
    }
  }
  }  // heights: odd, even (rows in pairs) and one row
}

TEST(PngTest, AnythingButPlainGreyscaleIsLeftToLibpng) {
  const std::vector<std::uint16_t> pixels = Scores(20, 10, 1, 255);
  std::vector<std::uint8_t> filtered;
  // An ancillary chunk: libpng reads it, the fast path does not take it.
  const std::vector<std::uint8_t> with_text = LibpngGrey(pixels, 20, 10, 8, PNG_ALL_FILTERS, true);
  EXPECT_FALSE(InflatePlainGreyPng(with_text, 20, 10, 8, &filtered));
  EXPECT_EQ(DecodePng(with_text, "text.png").samples, pixels);
  // Another size or depth than asked for.
  const std::vector<std::uint8_t> plain = LibpngGrey(pixels, 20, 10, 8, PNG_ALL_FILTERS);
  EXPECT_FALSE(InflatePlainGreyPng(plain, 21, 10, 8, &filtered));
  EXPECT_FALSE(InflatePlainGreyPng(plain, 20, 10, 16, &filtered));
  // A flipped bit in the image data: the chunk CRC no longer matches, and
  // libpng's error is what the caller sees.
  std::vector<std::uint8_t> corrupt = plain;
  corrupt[plain.size() - 12 - 6] ^= 0x10;  // inside the last IDAT, before its CRC
  EXPECT_FALSE(InflatePlainGreyPng(corrupt, 20, 10, 8, &filtered));
  try {
    DecodePng(corrupt, "corrupt.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("corrupt.png"), std::string::npos) << e.what();
  }
}

// `png` with a chunk of `type` and `data` (its CRC right) put before IEND.
std::vector<std::uint8_t> WithChunkBeforeIend(std::vector<std::uint8_t> png, const char type[4],
                                              const std::vector<std::uint8_t>& data) {
  std::vector<std::uint8_t> chunk;
  auto put32 = [&](std::uint32_t v) {
    for (int i = 0; i < 4; ++i) chunk.push_back(static_cast<std::uint8_t>(v >> (24 - 8 * i)));
  };
  put32(static_cast<std::uint32_t>(data.size()));
  chunk.insert(chunk.end(), type, type + 4);
  chunk.insert(chunk.end(), data.begin(), data.end());
  std::uint32_t crc = 0xffffffffu;  // CRC-32 over type and data, bitwise
  for (std::size_t i = 4; i < chunk.size(); ++i) {
    crc ^= chunk[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  put32(~crc);
  png.insert(png.end() - 12, chunk.begin(), chunk.end());  // IEND is the last 12 bytes
  return png;
}

TEST(PngTest, UnknownCriticalChunkAfterTheImageDataIsAnInputError) {
  // label_png_chunks found it: a chunk libpng cannot interpret ("IEDR": upper
  // case first letter = critical) after the IDATs was skipped unread by
  // DecodePng, which libpng's own reader (png_read_png) refuses.
  const std::vector<std::uint16_t> pixels = Scores(9, 12, 3, 255);
  const std::vector<std::uint8_t> plain = LibpngGrey(pixels, 9, 12, 8, PNG_ALL_FILTERS);
  const std::vector<std::uint8_t> critical = WithChunkBeforeIend(plain, "IEDR", std::vector<std::uint8_t>(13, 0));
  try {
    DecodePng(critical, "critical.png");
    FAIL() << "an unknown critical chunk was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("critical.png"), std::string::npos) << e.what();
  }
  // An unknown ancillary chunk (lower case first letter) is skipped, as the
  // PNG specification has it.
  const std::vector<std::uint8_t> ancillary = WithChunkBeforeIend(plain, "iEDR", std::vector<std::uint8_t>(13, 0));
  EXPECT_EQ(DecodePng(ancillary, "ancillary.png").samples, pixels);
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
