#include "imageio/png.h"

#include <png.h>
#include <zlib.h>

#include <cstring>
#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::imageio {
namespace {

void AppendBytes(png_structp png, png_bytep data, png_size_t length) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(png));
  out->insert(out->end(), data, data + length);
}

struct ReadCursor {
  std::span<const std::uint8_t> bytes;
  std::size_t offset = 0;
};

void ReadBytes(png_structp png, png_bytep data, png_size_t length) {
  auto* cursor = static_cast<ReadCursor*>(png_get_io_ptr(png));
  if (cursor->offset + length > cursor->bytes.size()) png_error(png, "truncated PNG");
  std::memcpy(data, cursor->bytes.data() + cursor->offset, length);
  cursor->offset += length;
}

[[noreturn]] void ThrowPngError(png_structp, png_const_charp message) {
  throw std::runtime_error(message);
}
void IgnoreWarning(png_structp, png_const_charp) {}

std::vector<std::uint8_t> Encode(const std::uint8_t* rows_bytes, int width, int height,
                                 int color_type, int bit_depth, int row_stride) {
  std::vector<std::uint8_t> out;
  png_structp png =
      png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, ThrowPngError, IgnoreWarning);
  png_infop info = png_create_info_struct(png);
  try {
    png_set_write_fn(png, &out, AppendBytes, nullptr);
    // Labels are large flat regions: the Up filter plus run-length matching
    // gives the size of default deflate at well under its time (see
    // imageio/png_benchmark.cc). Fixed settings: the same bytes on every run.
    png_set_compression_level(png, 6);
    png_set_filter(png, 0, PNG_FILTER_UP);
    png_set_compression_strategy(png, Z_RLE);
    png_set_IHDR(png, info, width, height, bit_depth, color_type, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < height; ++y)
      png_write_row(png, const_cast<png_bytep>(rows_bytes + static_cast<std::size_t>(y) * row_stride));
    png_write_end(png, nullptr);
  } catch (...) {
    png_destroy_write_struct(&png, &info);
    throw;
  }
  png_destroy_write_struct(&png, &info);
  return out;
}

}  // namespace

std::vector<std::uint8_t> EncodePng16(std::span<const std::uint16_t> pixels, int width,
                                      int height) {
  // PNG stores 16-bit samples big-endian.
  std::vector<std::uint8_t> big_endian(pixels.size() * 2);
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    big_endian[2 * i] = static_cast<std::uint8_t>(pixels[i] >> 8);
    big_endian[2 * i + 1] = static_cast<std::uint8_t>(pixels[i] & 0xff);
  }
  return Encode(big_endian.data(), width, height, PNG_COLOR_TYPE_GRAY, 16, width * 2);
}

std::vector<std::uint8_t> EncodePngRgb8(std::span<const std::uint8_t> rgb, int width, int height) {
  return Encode(rgb.data(), width, height, PNG_COLOR_TYPE_RGB, 8, width * 3);
}

Image DecodePng(std::span<const std::uint8_t> bytes, const std::string& source, PngExpect expect) {
  if (bytes.size() < 8 || png_sig_cmp(bytes.data(), 0, 8) != 0)
    throw InputError(source, "not a PNG file");
  png_structp png =
      png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, ThrowPngError, IgnoreWarning);
  png_infop info = png_create_info_struct(png);
  Image image;
  try {
    ReadCursor cursor{bytes, 0};
    png_set_read_fn(png, &cursor, ReadBytes);
    png_read_info(png, info);
    const png_uint_32 declared_width = png_get_image_width(png, info);
    const png_uint_32 declared_height = png_get_image_height(png, info);
    if ((expect.width > 0 && declared_width != static_cast<png_uint_32>(expect.width)) ||
        (expect.height > 0 && declared_height != static_cast<png_uint_32>(expect.height)))
      throw InputError(source, "header", "IHDR",
                       "image is " + std::to_string(declared_width) + "x" +
                           std::to_string(declared_height) + ", expected " +
                           std::to_string(expect.width) + "x" + std::to_string(expect.height));
    // The fewest raw bytes the header implies (1 bit a pixel, a filter byte a
    // row) against what deflate can expand the file to: 1032:1 at the most,
    // plus a margin for tiny files.
    constexpr std::uint64_t kDeflateMaxRatio = 1032;
    const std::uint64_t raw_min =
        (std::uint64_t{declared_width} * declared_height + 7) / 8 + declared_height;
    if (raw_min > kDeflateMaxRatio * bytes.size() + (std::uint64_t{1} << 16))
      throw InputError(source, "header", "IHDR",
                       "declares " + std::to_string(declared_width) + "x" +
                           std::to_string(declared_height) + " pixels, more than " +
                           std::to_string(bytes.size()) + " bytes of PNG can hold");
    const int color_type = png_get_color_type(png, info);
    const int depth = png_get_bit_depth(png, info);
    if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
    if (color_type == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
    if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
    if (color_type & PNG_COLOR_MASK_ALPHA || png_get_valid(png, info, PNG_INFO_tRNS))
      png_set_strip_alpha(png);
    png_read_update_info(png, info);
    image.width = static_cast<int>(png_get_image_width(png, info));
    image.height = static_cast<int>(png_get_image_height(png, info));
    image.channels = png_get_channels(png, info);
    image.bit_depth = png_get_bit_depth(png, info);
    const std::size_t row_bytes = png_get_rowbytes(png, info);
    std::vector<std::uint8_t> raw(row_bytes * image.height);
    std::vector<png_bytep> rows(image.height);
    for (int y = 0; y < image.height; ++y) rows[y] = raw.data() + y * row_bytes;
    png_read_image(png, rows.data());
    png_read_end(png, nullptr);
    const std::size_t count = static_cast<std::size_t>(image.width) * image.height * image.channels;
    image.samples.resize(count);
    if (image.bit_depth == 16) {
      for (std::size_t i = 0; i < count; ++i)
        image.samples[i] = static_cast<std::uint16_t>(raw[2 * i] << 8 | raw[2 * i + 1]);
    } else {
      for (int y = 0; y < image.height; ++y)
        for (std::size_t x = 0; x < static_cast<std::size_t>(image.width) * image.channels; ++x)
          image.samples[y * image.width * image.channels + x] = raw[y * row_bytes + x];
    }
  } catch (const std::runtime_error& e) {
    png_destroy_read_struct(&png, &info, nullptr);
    if (dynamic_cast<const InputError*>(&e)) throw;
    throw InputError(source, std::string("corrupt PNG: ") + e.what());
  }
  png_destroy_read_struct(&png, &info, nullptr);
  return image;
}

Image ReadPng(const std::filesystem::path& path, PngExpect expect) {
  return DecodePng(ReadFileBytes(path), path.string(), expect);
}

}  // namespace bev::imageio
