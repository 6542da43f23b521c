#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstdlib>
#include <vector>

#include "imageio/png.h"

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
