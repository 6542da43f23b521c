#include <benchmark/benchmark.h>

#include "records/tar_shards.h"
#include "testing/testing.h"

namespace bev::records {
namespace {

// Packing cost per sample at label-like member sizes (a ~4 KB label PNG and a
// ~2 KB JSON): the sequential phase's share of a generate run.
void BM_WriteTarShard(benchmark::State& state) {
  const auto dir = testing::MakeTempDir("tar-bench");
  const std::size_t count = static_cast<std::size_t>(state.range(0));
  const ShardSample sample{"0123456789abcdef0123456789abcdef",
                           {{"labels.png", std::vector<std::uint8_t>(4000, 7)},
                            {"json", std::vector<std::uint8_t>(2000, 'j')}}};
  std::uint64_t bytes = 0;
  for (auto _ : state) {
    const ShardEntry entry =
        WriteTarShard(dir / "bench.tar", count, [&](std::size_t) { return sample; });
    bytes += entry.filesize;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * count));
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes));
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_WriteTarShard)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bev::records

BENCHMARK_MAIN();
