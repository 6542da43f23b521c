// shards/index.json, the wids shard index (records/tar_shards.h).
#include "fuzz_support.h"
#include "records/tar_shards.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    (void)bev::records::ReadShardIndex(bev::fuzz::InputAsFile(data, size, "index.json"));
  });
  return 0;
}
