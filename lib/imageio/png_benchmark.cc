#include <benchmark/benchmark.h>
#include <zlib.h>

#include <cstdint>
#include <cstdlib>
#include <vector>

#include "imageio/png.h"
#include "imageio/rle_deflate.h"

namespace bev::imageio {
namespace {

// A label-like 200 x 196 image: a few large regions of constant bits with
// ragged edges, like a real BEV label, so zlib sees realistic runs.
std::vector<std::uint16_t> LabelLikeImage() {
  std::vector<std::uint16_t> pixels(200 * 196);
  for (int row = 0; row < 196; ++row)
    for (int col = 0; col < 200; ++col) {
      std::uint16_t bits = 0;
      if (std::abs(col - 100) < row / 2 + (row * 7 + col) % 3) bits |= 1;       // road wedge
      if ((col / 9 + row / 13) % 7 == 0) bits |= 1 << 4;                         // boxes
      if (std::abs(col - 100) > row) bits |= 1 << 14;                            // outside FoV
      pixels[row * 200 + col] = bits;
    }
  return pixels;
}

void BM_EncodeLabelPng(benchmark::State& state) {
  const std::vector<std::uint16_t> pixels = LabelLikeImage();
  std::size_t bytes = 0;
  for (auto _ : state) {
    const std::vector<std::uint8_t> png = EncodePng16(pixels, 200, 196);
    bytes = png.size();
    benchmark::DoNotOptimize(png.data());
  }
  state.counters["png_bytes"] = static_cast<double>(bytes);
  state.counters["labels/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EncodeLabelPng);

// The label's image data as EncodePng16 filters it (Up), deflated by zlib
// itself (arg 0, a reused stream, as the encoder did before) or by
// DeflateRleLikeZlib (arg 1): the same bytes.
void BM_DeflateLabelData(benchmark::State& state) {
  const std::vector<std::uint16_t> pixels = LabelLikeImage();
  std::vector<std::uint8_t> filtered;
  for (int row = 0; row < 196; ++row) {
    filtered.push_back(2);
    for (int col = 0; col < 200; ++col) {
      const std::uint16_t v = pixels[row * 200 + col], above = row > 0 ? pixels[(row - 1) * 200 + col] : 0;
      filtered.push_back(static_cast<std::uint8_t>((v >> 8) - (above >> 8)));
      filtered.push_back(static_cast<std::uint8_t>(v - above));
    }
  }
  z_stream stream{};
  deflateInit2(&stream, 6, Z_DEFLATED, -15, 8, Z_RLE);
  std::vector<std::uint8_t> out;
  for (auto _ : state) {
    out.clear();
    if (state.range(0) == 0) {
      deflateReset(&stream);
      out.resize(deflateBound(&stream, filtered.size()));
      stream.next_in = filtered.data();
      stream.avail_in = static_cast<uInt>(filtered.size());
      stream.next_out = out.data();
      stream.avail_out = static_cast<uInt>(out.size());
      deflate(&stream, Z_FINISH);
      out.resize(stream.total_out);
    } else {
      DeflateRleLikeZlib(filtered, &out);
    }
    benchmark::DoNotOptimize(out.data());
  }
  deflateEnd(&stream);
  state.counters["deflated_bytes"] = static_cast<double>(out.size());
  state.SetLabel(state.range(0) == 0 ? "zlib" : "DeflateRleLikeZlib");
}
BENCHMARK(BM_DeflateLabelData)->Arg(0)->Arg(1);

void BM_DecodeLabelPng(benchmark::State& state) {
  const std::vector<std::uint8_t> png = EncodePng16(LabelLikeImage(), 200, 196);
  for (auto _ : state) benchmark::DoNotOptimize(DecodePng(png, "bench").samples.data());
  state.counters["labels/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_DecodeLabelPng);

}  // namespace
}  // namespace bev::imageio

BENCHMARK_MAIN();
