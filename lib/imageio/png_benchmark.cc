#include <benchmark/benchmark.h>
#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <random>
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

// A camera label as a busy street gives it (200 x 196, the pon preset's 14
// layers and the invalid bit 14): a winding road with a cross street, kerbside
// walkways, a crossing and a car park; 60 parked and moving boxes of ten
// classes; outside the field of view, the LiDAR shadows behind the boxes and
// scattered unobserved far cells invalid. Its edges are slanted and curved:
// deflate alternates ~5 500 literals with ~1 000 runs (the labels of
// scripts/bench.sh's city average ~3 000 and ~900).
std::vector<std::uint16_t> CityLabelImage(unsigned seed) {
  constexpr int kCols = 200, kRows = 196;
  struct Box {
    double x, z, cos_yaw, sin_yaw, half_length, half_width;
    std::uint16_t bit;
  };
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  const double phase = 6.3 * unit(rng);  // where along the road
  std::vector<Box> boxes;
  for (int i = 0; i < 60; ++i) {
    const double z = 3 + 45 * unit(rng), x = (2 * unit(rng) - 1) * 0.6 * z;
    const double yaw = i % 2 == 0 ? 0.1 * (2 * unit(rng) - 1) : 6.3 * unit(rng);
    const bool pedestrian = i % 5 == 0;
    boxes.push_back({x, z, std::cos(yaw), std::sin(yaw), pedestrian ? 0.4 : 2.3,
                     pedestrian ? 0.4 : 0.95, static_cast<std::uint16_t>(1 << (4 + i % 10))});
  }
  std::vector<std::uint16_t> pixels(kCols * kRows);
  for (int row = 0; row < kRows; ++row)
    for (int col = 0; col < kCols; ++col) {
      const double x = (col + 0.5 - 100) * 0.25, z = 1 + (row + 0.5) * 0.25;
      std::uint16_t bits = 0;
      const double offset = std::abs(x - 3 * std::sin(z / 9 + phase)), kerb = 6 + 2 * std::sin(z / 5 + phase);
      const bool cross_street = std::abs(z - 30 - 2 * std::sin(x / 7)) < 5;
      if (offset < kerb || cross_street) bits |= 1;                                  // road
      if ((offset < kerb && z > 21 && z < 24) || (cross_street && std::abs(x - 8) < 1.5)) bits |= 2;
      if (!cross_street && offset >= kerb && offset < kerb + 3.5) bits |= 4;         // walkway
      if (x > 12 && z > 36 && z < 46 + 2 * std::sin(x / 3)) bits |= 8;               // car park
      bool shadowed = false;
      for (const Box& b : boxes) {
        const double dx = x - b.x, dz = z - b.z;
        const double along = dx * b.cos_yaw + dz * b.sin_yaw, across = dz * b.cos_yaw - dx * b.sin_yaw;
        if (std::abs(along) < b.half_length && std::abs(across) < b.half_width) bits |= b.bit;
        // Behind the box as seen from the sensor: farther, and the sine of
        // the angle between the two directions under half_length / range.
        const double range = std::hypot(b.x, b.z), cell_range = std::hypot(x, z);
        if (cell_range > range + b.half_width && std::abs(x * b.z - z * b.x) < cell_range * b.half_length)
          shadowed = true;
      }
      const bool in_view = std::abs(x) < 0.64 * z;
      const bool unobserved = z > 35 && (col * 7919 + row * 104729) % 11 == 0;
      if (!in_view || shadowed || unobserved) bits |= 1 << 14;
      pixels[row * kCols + col] = bits;
    }
  return pixels;
}

// Sixteen different such labels in turn: one label encoded over and over
// would let the branch predictor learn its symbols, which no run allows.
void BM_EncodeCityLabelPng(benchmark::State& state) {
  std::vector<std::vector<std::uint16_t>> labels;
  for (unsigned seed = 0; seed < 16; ++seed) labels.push_back(CityLabelImage(seed));
  std::size_t bytes = 0, next = 0;
  for (auto _ : state) {
    const std::vector<std::uint8_t> png = EncodePng16(labels[next], 200, 196);
    next = (next + 1) % labels.size();
    bytes += png.size();
    benchmark::DoNotOptimize(png.data());
  }
  state.counters["png_bytes"] = static_cast<double>(bytes) / static_cast<double>(state.iterations());
  state.counters["labels/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EncodeCityLabelPng);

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
