// PNG decoding past the CRCs: the input is a list of chunks (type + data) that
// the harness assembles into a PNG with the signature, right lengths and right
// CRCs, so mutations reach IHDR parsing, inflate and unfiltering instead of
// dying at a CRC check. Differential: imageio's own fast path (libdeflate +
// its unfiltering, under DecodePng, InflatePlainGreyPng and
// UnfilterGrey8Interleaved) and eval's per-layer PNG reader
// (DecodePredictionLevels) against libpng's high-level reader (png_read_png),
// set up here, independently of DecodePng's libpng path.
//
// Input: byte 0 options, byte 1 a chunk index, then chunks, each a 4-byte
// type, a 2-byte big-endian length and that many data bytes (fewer at the
// end). A chunk of the pseudo-type "zRAW" is raw image data (filter byte +
// row, per row) that the harness deflates itself (data[0]: zlib window
// 2^9 .. 2^15 and level; data[1]: into 1 .. 4 IDAT chunks), so the mutator
// controls filter types and residuals directly.
//   options bits 0-3: lanes - 1 for UnfilterGrey8Interleaved (1 .. 16)
//           bit 4: odd lanes get a plane of zeros instead (lane independence)
//           bit 5: stride 32 instead of 16
//           bit 6: break the CRC of chunk (byte 1 % chunks)
//           bit 7: also DecodePredictionLevels with 1 .. 3 layers (byte 1 / 16)
#include <png.h>
#include <zlib.h>

#include <algorithm>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "eval/metrics.h"
#include "eval/predictions.h"
#include "fuzz_support.h"
#include "imageio/png.h"

namespace {

[[noreturn]] void Finding(const char* what) {
  std::fprintf(stderr, "FINDING: %s\n", what);
  std::abort();
}

void PutBigEndian32(std::vector<std::uint8_t>* out, std::uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<std::uint8_t>(v >> shift));
}

void AppendChunk(std::vector<std::uint8_t>* png, const std::uint8_t type[4], const std::uint8_t* data,
                 std::size_t length, bool break_crc) {
  PutBigEndian32(png, static_cast<std::uint32_t>(length));
  const std::size_t start = png->size();
  png->insert(png->end(), type, type + 4);
  png->insert(png->end(), data, data + length);
  std::uint32_t crc = static_cast<std::uint32_t>(::crc32(0, png->data() + start, static_cast<uInt>(length + 4)));
  if (break_crc) crc ^= 1;
  PutBigEndian32(png, crc);
}

// deflates `raw` as zlib with a 2^window_bits window at `level`.
std::vector<std::uint8_t> Deflate(const std::uint8_t* raw, std::size_t size, int window_bits, int level) {
  z_stream z{};
  if (deflateInit2(&z, level, Z_DEFLATED, window_bits, 8, Z_DEFAULT_STRATEGY) != Z_OK) std::abort();
  // deflateBound is not always enough for an empty input with a small window: grow as needed.
  std::vector<std::uint8_t> out(deflateBound(&z, static_cast<uLong>(size)) + 64);
  z.next_in = const_cast<Bytef*>(raw);
  z.avail_in = static_cast<uInt>(size);
  for (;;) {
    z.next_out = out.data() + z.total_out;
    z.avail_out = static_cast<uInt>(out.size() - z.total_out);
    const int status = deflate(&z, Z_FINISH);
    if (status == Z_STREAM_END) break;
    if (status != Z_OK && status != Z_BUF_ERROR) std::abort();
    out.resize(out.size() * 2);
  }
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

struct Assembled {
  std::vector<std::uint8_t> png;
  bool have_header = false;  // the first chunk is a 13-byte IHDR
  std::uint32_t width = 0, height = 0;
  int bit_depth = 0, color_type = 0, interlace = 0;
};

Assembled Assemble(const std::uint8_t* data, std::size_t size, bool break_crc, std::size_t broken) {
  static const std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static const std::uint8_t kIdat[4] = {'I', 'D', 'A', 'T'};
  Assembled a;
  a.png.assign(kSignature, kSignature + 8);
  // First the chunk list, so the broken CRC can be chosen among them.
  struct Piece {
    const std::uint8_t* type;
    const std::uint8_t* data;
    std::size_t length;
  };
  std::vector<Piece> pieces;
  std::vector<std::vector<std::uint8_t>> deflated;
  deflated.reserve(size / 6 + 1);
  std::size_t at = 0;
  while (at + 6 <= size) {
    const std::uint8_t* type = data + at;
    std::size_t length = std::size_t{data[at + 4]} << 8 | data[at + 5];
    at += 6;
    if (length > size - at) length = size - at;
    const std::uint8_t* body = data + at;
    at += length;
    if (std::memcmp(type, "zRAW", 4) == 0) {
      const int window_bits = 9 + std::min(6, (length > 0 ? body[0] : 0) & 7);
      const int level = length > 0 ? (body[0] >> 3) % 10 : 6;
      const std::size_t parts = 1 + (length > 1 ? body[1] % 4 : 0);
      const std::size_t skip = std::min<std::size_t>(2, length);
      deflated.push_back(Deflate(body + skip, length - skip, window_bits, level));
      const std::vector<std::uint8_t>& z = deflated.back();
      for (std::size_t p = 0; p < parts; ++p) {
        const std::size_t from = z.size() * p / parts, to = z.size() * (p + 1) / parts;
        pieces.push_back({kIdat, z.data() + from, to - from});
      }
      continue;
    }
    pieces.push_back({type, body, length});
  }
  for (std::size_t i = 0; i < pieces.size(); ++i)
    AppendChunk(&a.png, pieces[i].type, pieces[i].data, pieces[i].length,
                break_crc && i == broken % pieces.size());
  if (!pieces.empty() && std::memcmp(pieces[0].type, "IHDR", 4) == 0 && pieces[0].length == 13) {
    const std::uint8_t* h = pieces[0].data;
    a.have_header = true;
    a.width = std::uint32_t{h[0]} << 24 | std::uint32_t{h[1]} << 16 | std::uint32_t{h[2]} << 8 | h[3];
    a.height = std::uint32_t{h[4]} << 24 | std::uint32_t{h[5]} << 16 | std::uint32_t{h[6]} << 8 | h[7];
    a.bit_depth = h[8];
    a.color_type = h[9];
    a.interlace = h[12];
  }
  return a;
}

// ---- The reference: libpng's png_read_png, error handling by longjmp -------

struct Cursor {
  const std::uint8_t* data;
  std::size_t size;
  std::size_t offset;
};

void ReadFromCursor(png_structp png, png_bytep out, png_size_t length) {
  auto* cursor = static_cast<Cursor*>(png_get_io_ptr(png));
  if (length > cursor->size - cursor->offset) png_error(png, "truncated");
  std::memcpy(out, cursor->data + cursor->offset, length);
  cursor->offset += length;
}
void QuietError(png_structp png, png_const_charp) { png_longjmp(png, 1); }
void QuietWarning(png_structp, png_const_charp) {}

struct Reference {
  int width = 0, height = 0, channels = 0, bit_depth = 0;
  std::vector<std::uint16_t> samples;
};

// What DecodePng promises: palette -> RGB, grey < 8 bits -> 8, alpha and
// tRNS dropped, depth otherwise kept, interlacing undone.
bool ReferenceDecode(const std::vector<std::uint8_t>& bytes, Reference* out) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, QuietError, QuietWarning);
  png_infop info = png_create_info_struct(png);
  Cursor cursor{bytes.data(), bytes.size(), 0};
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_set_read_fn(png, &cursor, ReadFromCursor);
  png_read_png(png, info, PNG_TRANSFORM_EXPAND | PNG_TRANSFORM_STRIP_ALPHA, nullptr);
  const int width = static_cast<int>(png_get_image_width(png, info));
  const int height = static_cast<int>(png_get_image_height(png, info));
  const int channels = png_get_channels(png, info);
  const int depth = png_get_bit_depth(png, info);
  png_bytepp rows = png_get_rows(png, info);
  // No libpng call below can fail: safe to allocate.
  out->width = width;
  out->height = height;
  out->channels = channels;
  out->bit_depth = depth;
  const std::size_t per_row = static_cast<std::size_t>(width) * channels;
  out->samples.resize(per_row * height);
  for (int y = 0; y < height; ++y)
    for (std::size_t x = 0; x < per_row; ++x)
      out->samples[y * per_row + x] =
          depth == 16 ? static_cast<std::uint16_t>(rows[y][2 * x] << 8 | rows[y][2 * x + 1]) : rows[y][x];
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

// Whether the reference may decode these bytes: DecodePng's decompression-bomb
// bound holds (so it would not refuse them for their size) and the image is
// at most 64 MB decoded.
bool ReferenceAffordable(const Assembled& a) {
  if (!a.have_header || a.width == 0 || a.height == 0 || a.width > 1000000 || a.height > 1000000) return false;
  const std::uint64_t raw_min = (std::uint64_t{a.width} * a.height + 7) / 8 + a.height;
  if (raw_min > 1032 * std::uint64_t{a.png.size()} + (std::uint64_t{1} << 16)) return false;
  return std::uint64_t{a.width} * a.height * 3 * 2 <= (std::uint64_t{64} << 20);
}

bool SameImage(const bev::imageio::Image& image, const Reference& ref) {
  return image.width == ref.width && image.height == ref.height && image.channels == ref.channels &&
         image.bit_depth == ref.bit_depth && image.samples == ref.samples;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const std::uint8_t options = data[0];
  const Assembled a = Assemble(data + 2, size - 2, (options & 0x40) != 0, data[1]);
  const std::vector<std::uint8_t>& png = a.png;

  bev::imageio::Image decoded;
  const bool decoded_ok = bev::fuzz::ExpectOnlyInputErrors([&] {
    decoded = bev::imageio::DecodePng(png, "chunks.png",
                                      a.have_header ? bev::imageio::PngExpect{static_cast<int>(a.width),
                                                                              static_cast<int>(a.height)}
                                                    : bev::imageio::PngExpect{});
  });
  // The fast path, as eval uses it.
  thread_local std::vector<std::uint8_t> filtered;
  const bool fast = a.have_header && a.width <= 1000000 && a.height <= 1000000 &&
                    bev::imageio::InflatePlainGreyPng(png, static_cast<int>(a.width), static_cast<int>(a.height),
                                                      a.bit_depth, &filtered);
  Reference ref;
  const bool affordable = ReferenceAffordable(a);
  const bool ref_ok = affordable && ReferenceDecode(png, &ref);
  if (bev::fuzz::Tracing())
    std::fprintf(stderr, "png %zu bytes, IHDR %d (%ux%u, depth %d, colour %d, interlace %d): DecodePng %d, fast path %d, libpng %d\n",
                 png.size(), a.have_header, a.width, a.height, a.bit_depth, a.color_type, a.interlace, decoded_ok, fast,
                 affordable ? int{ref_ok} : -1);
  if (fast && !decoded_ok) Finding("InflatePlainGreyPng took a PNG that DecodePng refuses");
  if (fast && !affordable) Finding("InflatePlainGreyPng took a PNG over DecodePng's size bound");
  if (affordable) {
    if (decoded_ok && !ref_ok) Finding("DecodePng decoded a PNG that libpng refuses");
    if (!decoded_ok && ref_ok) Finding("DecodePng refused a PNG that libpng decodes");
    if (decoded_ok && !SameImage(decoded, ref)) Finding("DecodePng and libpng decode different samples");
  }
  if (fast && a.bit_depth == 8) {
    // The interleaved unfilter, lane by lane, against libpng.
    const std::size_t lanes = 1 + (options & 0x0f);
    const bool blank_odd = (options & 0x10) != 0;
    const std::size_t stride = (options & 0x20) ? 32 : 16;
    const std::size_t cells = std::size_t{a.width} * a.height;
    std::vector<std::uint8_t> blank(cells + a.height + 16, 0);
    std::vector<const std::uint8_t*> planes;
    for (std::size_t k = 0; k < lanes; ++k) planes.push_back(blank_odd && k % 2 ? blank.data() : filtered.data());
    std::vector<std::uint8_t> out(cells * stride, 0xAB);
    bev::imageio::UnfilterGrey8Interleaved(planes, static_cast<int>(a.width), static_cast<int>(a.height),
                                           out.data(), stride);
    for (std::size_t i = 0; i < cells; ++i)
      for (std::size_t k = 0; k < 16; ++k) {
        const std::uint8_t want = k < lanes && !(blank_odd && k % 2) ? static_cast<std::uint8_t>(ref.samples[i]) : 0;
        if (out[i * stride + k] != want) Finding("UnfilterGrey8Interleaved differs from libpng");
      }
  }
  if ((options & 0x80) && a.have_header && a.width >= 1 && a.height >= 1 &&
      std::uint64_t{a.width} * a.height <= 65536) {
    // eval's per-layer PNG reader: fast path or DecodePng per layer, then
    // the interleaved unfilter, into cell-major levels.
    bev::records::LabelSetSpec spec;
    spec.format_version = 2;
    spec.rows = static_cast<int>(a.height);
    spec.cols = static_cast<int>(a.width);
    spec.resolution_m = 1;
    const int layers = 1 + (data[1] >> 4) % 3;
    bev::eval::PredictionMembers members;
    for (int c = 0; c < layers; ++c) {
      spec.layer_names.push_back(std::string(1, static_cast<char>('a' + c)));
      members.emplace_back(spec.layer_names.back() + ".png", png);
    }
    spec.invalid_bit = layers;
    static const bev::eval::ScoreCuts byte_cuts = bev::eval::ByteScoreCuts(0.5);
    static const bev::eval::ScoreCuts float_cuts = bev::eval::FloatScoreCuts(0.5);
    std::vector<std::uint8_t> levels;
    std::vector<std::uint64_t> scratch;
    const bool eval_ok = bev::fuzz::ExpectOnlyInputErrors([&] {
      (void)bev::eval::DecodePredictionLevels(members, "k", "pred", spec, byte_cuts, float_cuts, &levels, &scratch);
    });
    const bool grey8 = decoded_ok && decoded.channels == 1 && decoded.bit_depth == 8;
    if (bev::fuzz::Tracing()) std::fprintf(stderr, "DecodePredictionLevels, %d layers: %d\n", layers, eval_ok);
    if (eval_ok != grey8) Finding("DecodePredictionLevels and DecodePng disagree on an 8-bit grey PNG");
    if (eval_ok) {
      const std::size_t stride = bev::eval::LevelStride(layers);
      for (std::size_t i = 0; i < spec.num_cells(); ++i)
        for (int c = 0; c < layers; ++c)
          if (levels[i * stride + c] != decoded.samples[i]) Finding("DecodePredictionLevels differs from DecodePng");
    }
  }
  return 0;
}
