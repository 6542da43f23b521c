// Tar shards (records/tar_shards.h): the member reader and the sample grouping.
#include "fuzz_support.h"
#include "records/tar_shards.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const std::filesystem::path path = bev::fuzz::InputAsFile(data, size, "shard-000000.tar");
    (void)bev::records::GroupTarSamples(path, bev::records::ReadTar(path));
  });
  return 0;
}
