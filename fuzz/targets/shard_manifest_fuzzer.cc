// shards/manifest.json (records/shard_manifest.h).
#include "fuzz_support.h"
#include "records/shard_manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const bev::records::ShardManifest manifest =
        bev::records::ReadShardManifest(bev::fuzz::InputAsFile(data, size, "manifest.json"));
    for (const bev::records::ManifestSample& sample : manifest.samples)
      if (sample.shard >= manifest.shards.size()) std::abort();
    (void)manifest.complete();
  });
  return 0;
}
