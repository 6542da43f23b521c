#include "pipeline/shard_output.h"

#include <gtest/gtest.h>

#include "core/files.h"
#include "records/tar_shards.h"
#include "testing/testing.h"

namespace bev::pipeline {
namespace {

TEST(ShardOutputTest, ParsesFormatsAndPartitions) {
  const OutputFormat both = ParseOutputFormat("shards,png");
  EXPECT_TRUE(both.png && both.shards);
  const OutputFormat shards = ParseOutputFormat("shards");
  EXPECT_TRUE(shards.shards && !shards.png);
  EXPECT_THROW(ParseOutputFormat("png,tar"), std::invalid_argument);
  EXPECT_THROW(ParseOutputFormat(""), std::invalid_argument);
  const Partition p = ParsePartition("2/5");
  EXPECT_EQ(p.index, 2);
  EXPECT_EQ(p.count, 5);
  for (const char* bad : {"5/5", "-1/3", "1/0", "1", "1/2x", "a/b"})
    EXPECT_THROW(ParsePartition(bad), std::invalid_argument) << bad;
}

TEST(ShardOutputTest, PartitionsDealSortedNamesRoundRobin) {
  // Sorted: a(2) b(0) c(3) d(1) -> ranks 0..3; partition 1 of 2 gets ranks 1, 3 = b, d.
  const std::vector<std::string> names = {"b", "d", "a", "c"};
  EXPECT_EQ(PartitionGroups(names, {1, 2}), (std::vector<bool>{true, true, false, false}));
  EXPECT_EQ(PartitionGroups(names, {0, 2}), (std::vector<bool>{false, false, true, true}));
  // Every group in exactly one of three partitions.
  std::vector<int> owners(names.size(), 0);
  for (int i = 0; i < 3; ++i) {
    const std::vector<bool> in = PartitionGroups(names, {i, 3});
    for (std::size_t g = 0; g < names.size(); ++g) owners[g] += in[g];
  }
  EXPECT_EQ(owners, (std::vector<int>{1, 1, 1, 1}));
}

void Stage(const std::filesystem::path& out, const std::string& key, std::size_t png_bytes) {
  WriteFileAtomic(StagedLabelPath(out, key), std::string(png_bytes, 'p'));
  WriteFileAtomic(StagedJsonPath(out, key), "{\"key\": \"" + key + "\"}\n");
}

TEST(ShardOutputTest, PacksInOrderListsMissingAndKeepsFinishedShards) {
  const auto out = testing::MakeTempDir("pack");
  std::vector<PackItem> items;
  for (int i = 0; i < 5; ++i) {
    const std::string key = "k" + std::to_string(i);
    if (i != 3) Stage(out, key, 100 + i);  // k3 "failed": nothing staged
    items.push_back({key, StagedLabelPath(out, key), static_cast<std::size_t>(i / 2)});
  }
  ShardOptions options;
  options.limits.max_samples = 2;
  options.split = "val";
  records::ShardManifest header;
  header.num_groups_total = 3;
  const PackReport first = PackShards(out, out, options, items, header);
  EXPECT_EQ(first.shards_written, 2u);
  EXPECT_EQ(first.samples, 4u);
  EXPECT_EQ(first.missing, 1u);
  const records::ShardManifest m = records::ReadShardManifest(out / "shards" / "manifest.json");
  EXPECT_EQ(m.missing, (std::vector<std::string>{"k3"}));
  EXPECT_FALSE(m.complete());
  ASSERT_EQ(m.shards.size(), 2u);
  EXPECT_EQ(m.shards[0].url, "val-000000.tar");
  EXPECT_EQ(m.shards[1].nsamples, 2u);  // k2, k4
  const auto shard1 = records::GroupTarSamples(out / "shards" / "val-000001.tar",
                                               records::ReadTar(out / "shards" / "val-000001.tar"));
  ASSERT_EQ(shard1.size(), 2u);
  EXPECT_EQ(shard1[1].key, "k4");
  EXPECT_EQ(shard1[1].members[0].suffix, "labels.png");
  EXPECT_EQ(shard1[1].members[0].bytes.size(), 104u);
  EXPECT_EQ(shard1[1].members[1].suffix, "json");

  // Rerun with nothing changed: both shards kept. Then k3 arrives: shard 0
  // (k0, k1) is kept, shard 1 now holds k2, k3 and a third holds k4.
  EXPECT_EQ(PackShards(out, out, options, items, header).shards_kept, 2u);
  Stage(out, "k3", 50);
  const PackReport third = PackShards(out, out, options, items, header);
  EXPECT_EQ(third.shards_kept, 1u);
  EXPECT_EQ(third.shards_written, 2u);
  EXPECT_TRUE(records::ReadShardManifest(out / "shards" / "manifest.json").complete());
  // A bigger shard limit leaves one shard; the stale numbered ones go.
  options.limits.max_samples = 5;
  PackShards(out, out, options, items, header);
  EXPECT_TRUE(std::filesystem::exists(out / "shards" / "val-000000.tar"));
  EXPECT_FALSE(std::filesystem::exists(out / "shards" / "val-000001.tar"));
  EXPECT_FALSE(std::filesystem::exists(out / "shards" / "val-000002.tar"));
}

TEST(ShardOutputTest, PartitionShardsCarryThePartitionInTheName) {
  const auto out = testing::MakeTempDir("pack");
  Stage(out, "a", 10);
  ShardOptions options;
  options.partition = {1, 4};
  PackShards(out, out, options, {{"a", StagedLabelPath(out, "a"), 0}}, {});
  EXPECT_TRUE(std::filesystem::exists(out / "shards" / "all-p1-000000.tar"));
  const records::ShardManifest m = records::ReadShardManifest(out / "shards" / "manifest.json");
  EXPECT_EQ(m.partition_index, 1);
  EXPECT_EQ(m.partition_count, 4);
}

}  // namespace
}  // namespace bev::pipeline
