// The label PNG deflater (imageio/rle_deflate.h), differential against zlib
// itself: the same raw deflate bytes for any input. Byte 0 picks the form of
// the rest: bit 0 clear, the bytes as they are; set, (value, count) pairs,
// each value repeated 1 + count times (x 16 with bit 1), so long runs, the
// 258-byte match limit and the 64 KB window slides are reached at once.
// Bits 2-5 pick zlib's level (1-9; Z_RLE must not depend on it).
#include <zlib.h>

#include <cstdio>
#include <cstdlib>
#include <vector>

#include "imageio/rle_deflate.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::uint8_t mode = data[0];
  std::vector<std::uint8_t> input;
  if ((mode & 1) == 0) {
    input.assign(data + 1, data + size);
  } else {
    const std::size_t scale = (mode & 2) != 0 ? 16 : 1;
    constexpr std::size_t kMaxInput = 1 << 19;
    for (std::size_t i = 1; i + 1 < size && input.size() < kMaxInput; i += 2)
      input.insert(input.end(), (1 + std::size_t{data[i + 1]}) * scale, data[i]);
  }
  const int level = 1 + ((mode >> 2) & 15) % 9;

  z_stream stream{};
  if (deflateInit2(&stream, level, Z_DEFLATED, -15, 8, Z_RLE) != Z_OK) std::abort();
  std::vector<std::uint8_t> zlib(deflateBound(&stream, input.size()) + 16);
  stream.next_in = input.data();
  stream.avail_in = static_cast<uInt>(input.size());
  stream.next_out = zlib.data();
  stream.avail_out = static_cast<uInt>(zlib.size());
  if (deflate(&stream, Z_FINISH) != Z_STREAM_END) std::abort();
  zlib.resize(stream.total_out);
  deflateEnd(&stream);

  std::vector<std::uint8_t> ours;
  bev::imageio::DeflateRleLikeZlib(input, &ours);
  if (ours != zlib) {
    std::fprintf(stderr, "FINDING: %zu input bytes deflate to %zu bytes, zlib's to %zu\n",
                 input.size(), ours.size(), zlib.size());
    std::abort();
  }
  return 0;
}
