#include <benchmark/benchmark.h>

#include <cstring>
#include <string>
#include <vector>

#include "dataset/argoverse/ply.h"

namespace bev::dataset::argoverse {
namespace {

// A sweep laid out exactly like the real Argoverse files (15-byte records).
std::vector<std::uint8_t> MakeArgoversePly(int num_points) {
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(num_points) +
      "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar intensity\n"
      "property ushort laser_number\nend_header\n";
  std::vector<std::uint8_t> bytes(header.begin(), header.end());
  bytes.resize(header.size() + static_cast<std::size_t>(num_points) * 15);
  std::uint8_t* p = bytes.data() + header.size();
  for (int i = 0; i < num_points; ++i, p += 15) {
    const float xyz[3] = {static_cast<float>(i % 100), static_cast<float>(i % 37), -0.3f};
    std::memcpy(p, xyz, 12);
    p[12] = static_cast<std::uint8_t>(i);
    const std::uint16_t laser = static_cast<std::uint16_t>(i % 32);
    std::memcpy(p + 13, &laser, 2);
  }
  return bytes;
}

// Bytes/s = MB/s of PLY parsed, from memory (no disk).
void BM_ParseArgoversePly(benchmark::State& state) {
  const std::vector<std::uint8_t> bytes = MakeArgoversePly(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    LidarSweep sweep = ParsePly(bytes, "bench.ply");
    benchmark::DoNotOptimize(sweep.points.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(bytes.size()));
}
BENCHMARK(BM_ParseArgoversePly)->Arg(91083)->Arg(110000);

}  // namespace
}  // namespace bev::dataset::argoverse

BENCHMARK_MAIN();
