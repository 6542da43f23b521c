#include "imageio/png.h"

#include <libdeflate.h>
#include <png.h>
#include <zlib.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/files.h"
#include "core/input_error.h"
#include "imageio/rle_deflate.h"

namespace bev::imageio {
namespace {

constexpr std::uint8_t kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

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
                                 int color_type, int bit_depth, int row_stride, bool adaptive = false) {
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
    if (adaptive) {
      png_set_filter(png, 0, PNG_ALL_FILTERS);
    } else {
      png_set_filter(png, 0, PNG_FILTER_UP);
      png_set_compression_strategy(png, Z_RLE);
    }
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


// ---- The plain-greyscale fast path (libdeflate + own unfiltering) ----------

std::uint32_t BigEndian32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} << 24 | std::uint32_t{p[1]} << 16 | std::uint32_t{p[2]} << 8 | p[3];
}

// A PNG of IHDR, IDAT..., IEND only, every CRC right: its header and data.
struct PlainPng {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  int bit_depth = 0;
  int color_type = 0;
  int interlace = 0;
  std::vector<std::span<const std::uint8_t>> idat;
};

bool ParsePlainPng(std::span<const std::uint8_t> bytes, PlainPng* png) {
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kPngSignature, 8) != 0) return false;
  std::size_t at = 8;
  bool have_header = false, ended = false;
  while (at + 12 <= bytes.size()) {
    const std::uint32_t length = BigEndian32(bytes.data() + at);
    if (length > bytes.size() - at - 12) return false;
    const std::uint8_t* type = bytes.data() + at + 4;
    const std::uint8_t* data = type + 4;
    // The CRC covers the type and the data.
    if (libdeflate_crc32(0, type, length + 4) != BigEndian32(data + length)) return false;
    at += 12 + std::size_t{length};
    if (!have_header) {
      if (std::memcmp(type, "IHDR", 4) != 0 || length != 13) return false;
      png->width = BigEndian32(data);
      png->height = BigEndian32(data + 4);
      png->bit_depth = data[8];
      png->color_type = data[9];
      if (data[10] != 0 || data[11] != 0) return false;  // compression, filter method
      png->interlace = data[12];
      have_header = true;
    } else if (std::memcmp(type, "IDAT", 4) == 0) {
      png->idat.emplace_back(data, length);
    } else if (std::memcmp(type, "IEND", 4) == 0) {
      ended = true;
      break;
    } else {
      return false;  // any other chunk: libpng decides
    }
  }
  return ended && !png->idat.empty();
}

struct Decompressor {
  libdeflate_decompressor* d = libdeflate_alloc_decompressor();
  ~Decompressor() { libdeflate_free_decompressor(d); }
};

// Inflates the image data of `png` (header already checked) into `filtered`
// plus 16 bytes of slack; false unless it is exactly `raw_size` bytes of
// rows whose filter types are all 0..4.
bool InflateRows(const PlainPng& png, std::size_t row_bytes, std::vector<std::uint8_t>* filtered) {
  thread_local Decompressor decompressor;
  thread_local std::vector<std::uint8_t> joined;
  if (decompressor.d == nullptr) return false;
  std::span<const std::uint8_t> stream = png.idat.front();
  if (png.idat.size() > 1) {
    joined.clear();
    for (const auto& part : png.idat) joined.insert(joined.end(), part.begin(), part.end());
    stream = joined;
  }
  // libpng inflates with the window the zlib header declares, so a distance
  // beyond it is an error there; the fast path takes a smaller window only
  // where no distance can exceed it (the data fits it, as libpng writes).
  const std::size_t raw_size = (row_bytes + 1) * png.height;
  if (stream.size() < 2) return false;
  const int window_bits = (stream[0] >> 4) + 8;
  if (window_bits < 15 && raw_size > (std::size_t{1} << window_bits)) return false;
  if (filtered->size() < raw_size + 16) filtered->resize(raw_size + 16);
  std::size_t consumed = 0;
  if (libdeflate_zlib_decompress_ex(decompressor.d, stream.data(), stream.size(), filtered->data(),
                                    raw_size, &consumed, nullptr) != LIBDEFLATE_SUCCESS ||
      consumed != stream.size())
    return false;
  std::memset(filtered->data() + raw_size, 0, 16);
  for (std::uint32_t y = 0; y < png.height; ++y)
    if ((*filtered)[y * (row_bytes + 1)] > 4) return false;
  return true;
}

// Header checks shared by both entry points; the bound is DecodePng's
// decompression-bomb rule, so the fast path never allocates more than libpng would.
bool PlainGreyHeaderOk(const PlainPng& png, std::size_t file_size) {
  if (png.color_type != 0 || png.interlace != 0 || (png.bit_depth != 8 && png.bit_depth != 16))
    return false;
  // libpng's default user limits.
  if (png.width == 0 || png.height == 0 || png.width > 1000000 || png.height > 1000000) return false;
  const std::uint64_t raw = (std::uint64_t{png.width} * png.bit_depth / 8 + 1) * png.height;
  return raw <= 1032 * std::uint64_t{file_size} + (std::uint64_t{1} << 16);
}

std::uint8_t Paeth(std::uint8_t a, std::uint8_t b, std::uint8_t c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

// Unfilters one image in place (row by row), `bpp` bytes per pixel.
void UnfilterRows(std::uint8_t* data, std::size_t row_bytes, std::uint32_t height, std::size_t bpp) {
  const std::size_t stride = row_bytes + 1;
  for (std::uint32_t y = 0; y < height; ++y) {
    std::uint8_t* row = data + y * stride + 1;
    const std::uint8_t* prev = y > 0 ? data + (y - 1) * stride + 1 : nullptr;
    const std::uint8_t filter = row[-1];
    switch (filter) {
      case 1:
        for (std::size_t i = bpp; i < row_bytes; ++i) row[i] = static_cast<std::uint8_t>(row[i] + row[i - bpp]);
        break;
      case 2:
        if (prev)
          for (std::size_t i = 0; i < row_bytes; ++i) row[i] = static_cast<std::uint8_t>(row[i] + prev[i]);
        break;
      case 3:
        for (std::size_t i = 0; i < row_bytes; ++i) {
          const int left = i >= bpp ? row[i - bpp] : 0;
          row[i] = static_cast<std::uint8_t>(row[i] + ((left + (prev ? prev[i] : 0)) >> 1));
        }
        break;
      case 4:
        for (std::size_t i = 0; i < row_bytes; ++i) {
          const std::uint8_t a = i >= bpp ? row[i - bpp] : 0;
          const std::uint8_t b = prev ? prev[i] : 0;
          const std::uint8_t c = prev && i >= bpp ? prev[i - bpp] : 0;
          row[i] = static_cast<std::uint8_t>(row[i] + Paeth(a, b, c));
        }
        break;
      default:
        break;
    }
  }
}

bool DecodePlainGrey(std::span<const std::uint8_t> bytes, PngExpect expect, Image* image) {
  PlainPng png;
  if (!ParsePlainPng(bytes, &png) || !PlainGreyHeaderOk(png, bytes.size())) return false;
  if ((expect.width > 0 && png.width != static_cast<std::uint32_t>(expect.width)) ||
      (expect.height > 0 && png.height != static_cast<std::uint32_t>(expect.height)))
    return false;
  const std::size_t bpp = static_cast<std::size_t>(png.bit_depth) / 8;
  const std::size_t row_bytes = png.width * bpp;
  thread_local std::vector<std::uint8_t> filtered;
  if (!InflateRows(png, row_bytes, &filtered)) return false;
  UnfilterRows(filtered.data(), row_bytes, png.height, bpp);
  image->width = static_cast<int>(png.width);
  image->height = static_cast<int>(png.height);
  image->channels = 1;
  image->bit_depth = png.bit_depth;
  image->samples.resize(std::size_t{png.width} * png.height);
  std::uint16_t* out = image->samples.data();
  for (std::uint32_t y = 0; y < png.height; ++y) {
    const std::uint8_t* row = filtered.data() + y * (row_bytes + 1) + 1;
    if (bpp == 2)
      for (std::uint32_t x = 0; x < png.width; ++x) *out++ = static_cast<std::uint16_t>(row[2 * x] << 8 | row[2 * x + 1]);
    else
      for (std::uint32_t x = 0; x < png.width; ++x) *out++ = row[x];
  }
  return true;
}

// ---- Label encoding: libpng's bytes without libpng's per-image set-up ----

void PutBigEndian32(std::uint32_t v, std::uint8_t* p) {
  p[0] = static_cast<std::uint8_t>(v >> 24);
  p[1] = static_cast<std::uint8_t>(v >> 16);
  p[2] = static_cast<std::uint8_t>(v >> 8);
  p[3] = static_cast<std::uint8_t>(v);
}

void AppendChunk(const char* type, const std::uint8_t* data, std::size_t length,
                 std::vector<std::uint8_t>* out) {
  const std::size_t at = out->size();
  out->resize(at + 12 + length);
  std::uint8_t* p = out->data() + at;
  PutBigEndian32(static_cast<std::uint32_t>(length), p);
  std::memcpy(p + 4, type, 4);
  if (length > 0) std::memcpy(p + 8, data, length);
  PutBigEndian32(static_cast<std::uint32_t>(libdeflate_crc32(0, p + 4, length + 4)), p + 8 + length);
}

// Writes the PNG libpng writes for this already filtered greyscale image
// data with level 6, Z_RLE and no ancillary chunk, byte for byte (tests
// compare the two): the same zlib stream, split into IDAT chunks of libpng's
// 8 KB buffer. Only for more than 16 KB of image data: below that libpng
// narrows the zlib window and rewrites the stream's header (small images go
// through libpng itself). The deflate data are zlib's, from DeflateRleLikeZlib
// (libpng set up ~270 KB of zlib state per image, and zlib's general loops
// then cost more than this one algorithm); the Adler-32 is libdeflate's
// vectorised one (zlib 1.2's scalar one was a sixth of the encoding).
std::vector<std::uint8_t> WriteGreyPng(std::span<std::uint8_t> filtered, int width, int height,
                                       int bit_depth) {
  thread_local std::vector<std::uint8_t> compressed;
  // RFC 1950: CMF 0x78 (deflate, 32 KB window), FLG with FLEVEL 0 (zlib's
  // for Z_RLE) and the check bits making CMF * 256 + FLG a multiple of 31.
  constexpr unsigned kCmf = 0x78, kFlg = (31 - (kCmf << 8) % 31) % 31;
  compressed.assign({kCmf, kFlg});
  DeflateRleLikeZlib(filtered, &compressed);
  const std::size_t compressed_size = compressed.size() + 4;
  compressed.resize(compressed_size);
  PutBigEndian32(libdeflate_adler32(1, filtered.data(), filtered.size()),
                 compressed.data() + compressed_size - 4);

  constexpr std::size_t kIdatBytes = 8192;  // libpng's PNG_ZBUF_SIZE
  std::vector<std::uint8_t> out;
  out.reserve(8 + 25 + compressed_size + 12 * (compressed_size / kIdatBytes + 1) + 12);
  out.resize(8);
  std::memcpy(out.data(), kPngSignature, 8);
  std::uint8_t header[13] = {};
  PutBigEndian32(static_cast<std::uint32_t>(width), header);
  PutBigEndian32(static_cast<std::uint32_t>(height), header + 4);
  header[8] = static_cast<std::uint8_t>(bit_depth);  // colour type 0 (grey), no interlace
  AppendChunk("IHDR", header, sizeof header, &out);
  for (std::size_t at = 0; at < compressed_size; at += kIdatBytes)
    AppendChunk("IDAT", compressed.data() + at, std::min(kIdatBytes, compressed_size - at), &out);
  AppendChunk("IEND", nullptr, 0, &out);
  return out;
}

}  // namespace

std::vector<std::uint8_t> EncodePng16(std::span<const std::uint16_t> pixels, int width,
                                      int height) {
  if (width <= 0 || height <= 0 || pixels.size() != std::size_t(width) * std::size_t(height))
    throw std::invalid_argument("EncodePng16: " + std::to_string(pixels.size()) + " pixels for " +
                                std::to_string(width) + "x" + std::to_string(height));
  // The image data: per row the Up filter byte, then each big-endian sample
  // minus the one above it (PNG's filters work on bytes).
  const std::size_t row_bytes = 1 + 2 * std::size_t(width);
  const std::size_t data_size = row_bytes * std::size_t(height);
  if (data_size <= 16384 || height == 1) {  // libpng's own choices differ there: let it write
    std::vector<std::uint8_t> big_endian(pixels.size() * 2);
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      big_endian[2 * i] = static_cast<std::uint8_t>(pixels[i] >> 8);
      big_endian[2 * i + 1] = static_cast<std::uint8_t>(pixels[i] & 0xff);
    }
    return Encode(big_endian.data(), width, height, PNG_COLOR_TYPE_GRAY, 16, width * 2);
  }
  // Per thread, kept: every byte is written below (no zero-fill per label).
  thread_local std::vector<std::uint8_t> filtered;
  if (filtered.size() < data_size) filtered.resize(data_size);
  for (int y = 0; y < height; ++y) {
    const std::uint16_t* row = pixels.data() + std::size_t(y) * width;
    std::uint8_t* out = filtered.data() + std::size_t(y) * row_bytes;
    out[0] = 2;  // Up
    if (y == 0) {
      for (int x = 0; x < width; ++x) {
        out[1 + 2 * x] = static_cast<std::uint8_t>(row[x] >> 8);
        out[2 + 2 * x] = static_cast<std::uint8_t>(row[x]);
      }
    } else {
      const std::uint16_t* above = row - width;
      for (int x = 0; x < width; ++x) {
        out[1 + 2 * x] = static_cast<std::uint8_t>((row[x] >> 8) - (above[x] >> 8));
        out[2 + 2 * x] = static_cast<std::uint8_t>(row[x] - above[x]);
      }
    }
  }
  return WriteGreyPng(std::span(filtered.data(), data_size), width, height, 16);
}

std::vector<std::uint8_t> EncodePngGrey8(std::span<const std::uint8_t> grey, int width, int height) {
  return Encode(grey.data(), width, height, PNG_COLOR_TYPE_GRAY, 8, width, /*adaptive=*/true);
}

std::vector<std::uint8_t> EncodePngRgb8(std::span<const std::uint8_t> rgb, int width, int height) {
  return Encode(rgb.data(), width, height, PNG_COLOR_TYPE_RGB, 8, width * 3);
}

Image DecodePng(std::span<const std::uint8_t> bytes, const std::string& source, PngExpect expect) {
  if (bytes.size() < 8 || png_sig_cmp(bytes.data(), 0, 8) != 0)
    throw InputError(source, "not a PNG file");
  Image image;
  // Labels and score maps: plain greyscale, decoded without libpng.
  if (DecodePlainGrey(bytes, expect, &image)) return image;
  png_structp png =
      png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, ThrowPngError, IgnoreWarning);
  png_infop info = png_create_info_struct(png);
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
    // With the info struct, so chunks after the image data are read as chunks:
    // an unknown critical one is an error there too (nullptr only skips them).
    png_read_end(png, info);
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

bool InflatePlainGreyPng(std::span<const std::uint8_t> bytes, int width, int height, int bit_depth,
                         std::vector<std::uint8_t>* filtered) {
  PlainPng png;
  if (!ParsePlainPng(bytes, &png) || !PlainGreyHeaderOk(png, bytes.size())) return false;
  if (png.width != static_cast<std::uint32_t>(width) || png.height != static_cast<std::uint32_t>(height) ||
      png.bit_depth != bit_depth)
    return false;
  return InflateRows(png, png.width * static_cast<std::size_t>(bit_depth / 8), filtered);
}

namespace {

#if defined(__SSE2__)
// Transposes 16 x 16 bytes: out[j] byte k = in[k] byte j.
void Transpose16(const __m128i in[16], __m128i out[16]) {
  __m128i a[16], b[16];
  for (int i = 0; i < 8; ++i) {
    a[2 * i] = _mm_unpacklo_epi8(in[2 * i], in[2 * i + 1]);
    a[2 * i + 1] = _mm_unpackhi_epi8(in[2 * i], in[2 * i + 1]);
  }
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 2; ++j) {
      b[4 * i + 2 * j] = _mm_unpacklo_epi16(a[4 * i + j], a[4 * i + j + 2]);
      b[4 * i + 2 * j + 1] = _mm_unpackhi_epi16(a[4 * i + j], a[4 * i + j + 2]);
    }
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 4; ++j) {
      a[8 * i + 2 * j] = _mm_unpacklo_epi32(b[8 * i + j], b[8 * i + j + 4]);
      a[8 * i + 2 * j + 1] = _mm_unpackhi_epi32(b[8 * i + j], b[8 * i + j + 4]);
    }
  for (int j = 0; j < 8; ++j) {
    out[2 * j] = _mm_unpacklo_epi64(a[j], a[j + 8]);
    out[2 * j + 1] = _mm_unpackhi_epi64(a[j], a[j + 8]);
  }
}

__m128i LessEqual(__m128i u, __m128i v) { return _mm_cmpeq_epi8(_mm_min_epu8(u, v), u); }
__m128i AbsDiff(__m128i u, __m128i v) { return _mm_or_si128(_mm_subs_epu8(u, v), _mm_subs_epu8(v, u)); }
__m128i Select(__m128i mask, __m128i yes, __m128i no) {
  return _mm_or_si128(_mm_and_si128(mask, yes), _mm_andnot_si128(mask, no));
}
#endif

}  // namespace

void UnfilterGrey8Interleaved(std::span<const std::uint8_t* const> filtered, int width, int height,
                              std::uint8_t* out, std::size_t stride) {
  const std::size_t n = filtered.size();
  const std::size_t w = static_cast<std::size_t>(width);
  const std::size_t row_stride = w + 1;
#if defined(__SSE2__)
  static const std::uint8_t kZeros[32] = {};
  const __m128i zero = _mm_setzero_si128();
  const __m128i one = _mm_set1_epi8(1);
  // One row's residuals transposed (lane k = image k) and its filter masks.
  struct Lanes {
    __m128i v;  // wrapped: a vector of __m128i itself drops its alignment attribute
  };
  struct Row {
    std::vector<Lanes> residual;
    __m128i is_sub, is_up, is_avg, is_paeth;
  };
  auto prepare = [&](std::size_t y, Row* row) {
    alignas(16) std::uint8_t types[16] = {};
    for (std::size_t k = 0; k < n; ++k) types[k] = filtered[k][y * row_stride];
    const __m128i type = _mm_load_si128(reinterpret_cast<const __m128i*>(types));
    row->is_sub = _mm_cmpeq_epi8(type, _mm_set1_epi8(1));
    row->is_up = _mm_cmpeq_epi8(type, _mm_set1_epi8(2));
    row->is_avg = _mm_cmpeq_epi8(type, _mm_set1_epi8(3));
    row->is_paeth = _mm_cmpeq_epi8(type, _mm_set1_epi8(4));
    // Lanes without an image read zeros: filter 0, residual 0.
    const std::uint8_t* rows[16];
    for (std::size_t k = 0; k < 16; ++k) rows[k] = k < n ? filtered[k] + y * row_stride + 1 : kZeros;
    row->residual.resize((w + 15) / 16 * 16);
    for (std::size_t x0 = 0; x0 < w; x0 += 16) {
      __m128i in[16];
      for (std::size_t k = 0; k < 16; ++k)
        in[k] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rows[k] + (k < n ? x0 : 0)));
      __m128i columns[16];
      Transpose16(in, columns);
      for (std::size_t j = 0; j < 16; ++j) row->residual[x0 + j].v = columns[j];
    }
  };
  // One pixel of every lane: its residual plus the prediction its row's
  // filter makes from a (left), b (up) and c (up-left).
  auto step = [&](const Row& row, std::size_t x, __m128i a, __m128i b, __m128i c) {
    // Paeth in bytes: pa = |b - c|, pb = |a - c|, pc = |(b - c) + (a - c)|,
    // which is pa + pb (saturated: only compared with pa and pb) when
    // both differences have one sign, else |pa - pb|.
    const __m128i pa = AbsDiff(b, c);
    const __m128i pb = AbsDiff(a, c);
    const __m128i b_ge_c = _mm_cmpeq_epi8(_mm_max_epu8(b, c), b);
    const __m128i a_ge_c = _mm_cmpeq_epi8(_mm_max_epu8(a, c), a);
    const __m128i same_sign = _mm_cmpeq_epi8(b_ge_c, a_ge_c);
    const __m128i pc = Select(same_sign, _mm_adds_epu8(pa, pb), AbsDiff(pa, pb));
    const __m128i take_a = _mm_and_si128(LessEqual(pa, pb), LessEqual(pa, pc));
    const __m128i take_b = LessEqual(pb, pc);
    const __m128i paeth = Select(take_a, a, Select(take_b, b, c));
    // Average rounds down; _mm_avg_epu8 rounds up.
    const __m128i avg = _mm_sub_epi8(_mm_avg_epu8(a, b), _mm_and_si128(_mm_xor_si128(a, b), one));
    __m128i predicted = _mm_and_si128(row.is_sub, a);
    predicted = _mm_or_si128(predicted, _mm_and_si128(row.is_up, b));
    predicted = _mm_or_si128(predicted, _mm_and_si128(row.is_avg, avg));
    predicted = _mm_or_si128(predicted, _mm_and_si128(row.is_paeth, paeth));
    return _mm_add_epi8(row.residual[x].v, predicted);
  };
  auto store = [&](std::size_t y, std::size_t x, __m128i v) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + (y * w + x) * stride), v);
  };
  auto above = [&](std::size_t y, std::size_t x) {
    return y == 0 ? zero : _mm_loadu_si128(reinterpret_cast<const __m128i*>(out + ((y - 1) * w + x) * stride));
  };
  // Two rows at once, the second one pixel behind: its up neighbour is the
  // pixel the first row made one step before, so the two recurrences are
  // independent within a step and run side by side.
  Row first, second;
  std::size_t y = 0;
  for (; y + 1 < static_cast<std::size_t>(height); y += 2) {
    prepare(y, &first);
    prepare(y + 1, &second);
    __m128i a0 = zero, c0 = zero, a1 = zero;
    __m128i up1 = zero, up_left1 = zero;  // row y at x - 1 and x - 2
    for (std::size_t x = 0; x <= w; ++x) {
      __m128i value0 = zero;
      if (x < w) {
        const __m128i b0 = above(y, x);
        value0 = step(first, x, a0, b0, c0);
        store(y, x, value0);
        a0 = value0;
        c0 = b0;
      }
      if (x > 0) {
        a1 = step(second, x - 1, a1, up1, up_left1);
        store(y + 1, x - 1, a1);
      }
      up_left1 = up1;
      up1 = value0;
    }
  }
  if (y < static_cast<std::size_t>(height)) {
    prepare(y, &first);
    __m128i a = zero, c = zero;
    for (std::size_t x = 0; x < w; ++x) {
      const __m128i b = above(y, x);
      a = step(first, x, a, b, c);
      store(y, x, a);
      c = b;
    }
  }
#else
  for (std::size_t y = 0; y < static_cast<std::size_t>(height); ++y) {
    std::uint8_t* out_row = out + y * w * stride;
    for (std::size_t x = 0; x < w; ++x)
      for (std::size_t k = n; k < 16; ++k) out_row[x * stride + k] = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint8_t* row = filtered[k] + y * row_stride + 1;
      const std::uint8_t filter = row[-1];
      for (std::size_t x = 0; x < w; ++x) {
        const std::uint8_t a = x > 0 ? out_row[(x - 1) * stride + k] : 0;
        const std::uint8_t b = y > 0 ? out_row[x * stride + k - w * stride] : 0;
        const std::uint8_t c = x > 0 && y > 0 ? out_row[(x - 1) * stride + k - w * stride] : 0;
        const std::uint8_t predicted = filter == 1 ? a : filter == 2 ? b : filter == 3 ? static_cast<std::uint8_t>((a + b) >> 1) : filter == 4 ? Paeth(a, b, c) : 0;
        out_row[x * stride + k] = static_cast<std::uint8_t>(row[x] + predicted);
      }
    }
  }
#endif
}

Image ReadPng(const std::filesystem::path& path, PngExpect expect) {
  return DecodePng(ReadFileBytes(path), path.string(), expect);
}

}  // namespace bev::imageio
