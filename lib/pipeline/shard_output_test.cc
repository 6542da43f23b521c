#include "pipeline/shard_output.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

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

// The metadata as a DOM, the straightforward way, for the writer to match.
nlohmann::ordered_json Matrix(const Eigen::MatrixXd& m) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::ordered_json row = nlohmann::ordered_json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

constexpr std::array<std::string_view, 2> kTwoClasses = {"drivable_area", "car"};

TEST(SampleMetadataJsonTest, EqualsTheDomDumpByteForByte) {
  scene::Sample sample;
  sample.dataset = "nuscenes";
  sample.group = "scene-\"0061\"\\ é";  // quote, backslash and UTF-8 need escaping or not
  sample.token = "ca9a282c9e77460f8360f564131a8af5";
  scene::Camera camera;
  camera.channel = "CAM_FRONT";
  camera.key = "e3d495d4ac534d54b321f50006683844";
  camera.image_path = "samples/CAM_FRONT/n015\t.jpg";
  camera.timestamp = 1531883530412470;
  camera.width_px = 1600;
  camera.height_px = 900;
  camera.intrinsics << 1266.417203046554, 0.0, 816.2670197447984, -0.0, 1e-7, 1e20, 0.1, 1.0 / 3, 1;
  camera.ego_from_camera.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  camera.ego_from_camera.translation() << 1.70079118954, 0.0159456324149, 1.51095763913;
  camera.world_from_camera.linear() = Eigen::AngleAxisd(-2.1, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  camera.world_from_camera.translation() << 411.4199861830012, 1180.8977828908664, 1.5;
  SampleRecordContext context{.dataset_version = "v1.0-mini", .semantics = "bevforge",
                              .tool_version = "test", .timestamp_unit = "us", .grid = GridSpec{},
                              .classes = {kTwoClasses.begin(), kTwoClasses.end()}};

  const geom::Rigid3 world_from_ego = camera.world_from_camera * camera.ego_from_camera.inverse();
  nlohmann::ordered_json j;
  j["format"] = "bevforge-sample-v1";
  j["key"] = camera.key;
  j["dataset"] = sample.dataset;
  j["dataset_version"] = context.dataset_version;
  j["group"] = sample.group;
  j["sample_token"] = sample.token;
  j["sample_data_token"] = camera.key;
  j["camera"] = camera.channel;
  j["timestamp"] = camera.timestamp;
  j["timestamp_unit"] = context.timestamp_unit;
  j["image_path"] = camera.image_path;
  j["image_size"] = {{"width", camera.width_px}, {"height", camera.height_px}};
  j["intrinsics"] = Matrix(camera.intrinsics);
  j["ego_from_camera"] = Matrix(camera.ego_from_camera.matrix());
  j["world_from_ego"] = Matrix(world_from_ego.matrix());
  j["world_from_camera"] = Matrix(camera.world_from_camera.matrix());
  const GridSpec& g = context.grid;
  j["grid"] = {{"frame", "camera: x right, z forward (depth), metres"},
               {"x_min_m", g.x_min_m},         {"x_max_m", g.x_max_m()},
               {"z_min_m", g.z_min_m},         {"z_max_m", g.z_max_m()},
               {"resolution_m", g.resolution_m}, {"rows", g.rows}, {"cols", g.cols}};
  j["classes"] = {{{"name", "drivable_area"}, {"bit", 0}}, {{"name", "car"}, {"bit", 1}}};
  j["invalid_bit"] = 2;
  j["label_encoding"] = "16-bit greyscale PNG, value = sum of 2^bit, row 0 nearest (z_min)";
  j["semantics"] = "bevforge";
  j["tool"] = "bevforge";
  j["tool_version"] = "test";
  const std::string expected = j.dump() + "\n";
  EXPECT_EQ(SampleMetadataJson(sample, camera, context), expected);
  EXPECT_EQ(SampleMetadataJson(sample, camera, context), expected);  // the cached shared part
}

records::ShardSample Sample(const std::string& key, std::size_t png_bytes) {
  const std::string json = "{\"key\": \"" + key + "\"}\n";
  return {key,
          {{"labels.png", std::vector<std::uint8_t>(png_bytes, 'p')},
           {"json", std::vector<std::uint8_t>(json.begin(), json.end())}}};
}

std::string Key(int i) { return std::string("k").append(std::to_string(i)); }

std::vector<std::vector<std::string>> OneKeyEach(int n) {
  std::vector<std::vector<std::string>> keys;
  for (int i = 0; i < n; ++i) keys.push_back({Key(i)});
  return keys;
}

std::vector<std::string> ShardKeys(const std::filesystem::path& tar) {
  std::vector<std::string> keys;
  for (const records::ShardSample& s : records::GroupTarSamples(tar, records::ReadTar(tar)))
    keys.push_back(s.key);
  return keys;
}

TEST(ShardStreamTest, WritesInItemOrderListsMissingAndKeepsFinishedShards) {
  const auto out = testing::MakeTempDir("stream");
  ShardOptions options;
  options.limits.max_samples = 2;
  options.split = "val";
  records::ShardManifest header;
  header.num_groups_total = 3;
  const std::vector<std::size_t> groups = {0, 0, 1, 1, 2};
  {
    ShardStream stream(out, out, options, OneKeyEach(5), groups, header);
    // Handed in out of order, k3 failed: the tars still follow item order.
    stream.Submit(4, {Sample("k4", 104)});
    stream.Submit(2, {Sample("k2", 102)});
    stream.SubmitNothing(3);
    stream.Submit(0, {Sample("k0", 100)});
    stream.Submit(1, {Sample("k1", 101)});
    const PackReport report = stream.Finish();
    EXPECT_EQ(report.shards_written, 2u);
    EXPECT_EQ(report.samples, 4u);
    EXPECT_EQ(report.missing, 1u);
  }
  const records::ShardManifest m = records::ReadShardManifest(out / "shards" / "manifest.json");
  EXPECT_EQ(m.missing, (std::vector<std::string>{"k3"}));
  EXPECT_FALSE(m.complete());
  ASSERT_EQ(m.shards.size(), 2u);
  EXPECT_EQ(m.shards[0].url, "val-000000.tar");
  EXPECT_EQ(ShardKeys(out / "shards" / "val-000000.tar"), (std::vector<std::string>{"k0", "k1"}));
  const auto shard1 = records::GroupTarSamples(out / "shards" / "val-000001.tar",
                                               records::ReadTar(out / "shards" / "val-000001.tar"));
  ASSERT_EQ(shard1.size(), 2u);
  EXPECT_EQ(shard1[1].key, "k4");
  EXPECT_EQ(shard1[1].members[0].suffix, "labels.png");
  EXPECT_EQ(shard1[1].members[0].bytes.size(), 104u);
  EXPECT_EQ(shard1[1].members[1].suffix, "json");
  ASSERT_EQ(m.samples.size(), 4u);
  EXPECT_EQ(m.samples[3].key, "k4");
  EXPECT_EQ(m.samples[3].shard, 1u);
  EXPECT_EQ(m.samples[3].group_index, 2u);

  // Rerun, k3 now succeeds: shard 0 (k0, k1, closed by k2) is kept; shard 1
  // lacked k3, so it and what follows are written again: (k2, k3), (k4).
  {
    ShardStream stream(out, out, options, OneKeyEach(5), groups, header);
    EXPECT_TRUE(stream.ItemPacked(0) && stream.ItemPacked(1));
    EXPECT_FALSE(stream.ItemPacked(2) || stream.ItemPacked(3) || stream.ItemPacked(4));
    for (std::size_t i = 0; i < 2; ++i) stream.SubmitNothing(i);
    for (int i = 2; i < 5; ++i) stream.Submit(i, {Sample(Key(i), 50)});
    const PackReport report = stream.Finish();
    EXPECT_EQ(report.shards_kept, 1u);
    EXPECT_EQ(report.shards_written, 2u);
  }
  EXPECT_TRUE(records::ReadShardManifest(out / "shards" / "manifest.json").complete());
  EXPECT_EQ(ShardKeys(out / "shards" / "val-000002.tar"), (std::vector<std::string>{"k4"}));
  // Nothing changed: all three kept, every item packed.
  {
    ShardStream stream(out, out, options, OneKeyEach(5), groups, header);
    for (std::size_t i = 0; i < 5; ++i) EXPECT_TRUE(stream.ItemPacked(i)) << i;
    for (std::size_t i = 0; i < 5; ++i) stream.SubmitNothing(i);
    EXPECT_EQ(stream.Finish().shards_kept, 3u);
    EXPECT_TRUE(records::ReadShardManifest(out / "shards" / "manifest.json").complete());
  }
  // A sixth item: the old last shard ended the data, so it is not kept.
  {
    ShardStream stream(out, out, options, OneKeyEach(6), {0, 0, 1, 1, 2, 2}, header);
    EXPECT_TRUE(stream.ItemPacked(3));
    EXPECT_FALSE(stream.ItemPacked(4));
  }
  // A bigger shard limit: nothing kept, one shard, the stale numbered ones go.
  options.limits.max_samples = 5;
  {
    ShardStream stream(out, out, options, OneKeyEach(5), groups, header);
    EXPECT_FALSE(stream.ItemPacked(0));
    for (int i = 0; i < 5; ++i) stream.Submit(i, {Sample(Key(i), 50)});
    stream.Finish();
  }
  EXPECT_TRUE(std::filesystem::exists(out / "shards" / "val-000000.tar"));
  EXPECT_FALSE(std::filesystem::exists(out / "shards" / "val-000001.tar"));
  EXPECT_FALSE(std::filesystem::exists(out / "shards" / "val-000002.tar"));
}

TEST(ShardStreamTest, ResumesAnItemSplitAcrossShardsToTheSameBytes) {
  // Item 0 has three keys, shards hold two: a, b | c, d.
  const std::vector<std::vector<std::string>> keys = {{"a", "b", "c"}, {"d"}};
  const auto samples_of = [](std::size_t i) {
    return i == 0 ? std::vector<records::ShardSample>{Sample("a", 10), Sample("b", 11),
                                                      Sample("c", 12)}
                  : std::vector<records::ShardSample>{Sample("d", 13)};
  };
  ShardOptions options;
  options.limits.max_samples = 2;
  const auto one = testing::MakeTempDir("stream-one");
  {
    ShardStream stream(one, one, options, keys, {0, 1}, {});
    stream.Submit(0, samples_of(0));
    stream.Submit(1, samples_of(1));
    stream.Finish();
  }
  const auto resumed = testing::MakeTempDir("stream-resumed");
  {
    // Stopped after item 0: shard 0 closed (c started shard 1), shard 1 open.
    ShardStream stream(resumed, resumed, options, keys, {0, 1}, {});
    stream.Submit(0, samples_of(0));
  }
  EXPECT_TRUE(std::filesystem::exists(resumed / "shards" / "all-000000.tar"));
  EXPECT_FALSE(std::filesystem::exists(resumed / "shards" / "all-000001.tar"));
  for (const auto& entry : std::filesystem::directory_iterator(resumed / "shards"))
    EXPECT_FALSE(IsAtomicTempName(entry.path())) << entry.path();  // the open shard's temp went
  {
    ShardStream stream(resumed, resumed, options, keys, {0, 1}, {});
    EXPECT_FALSE(stream.ItemPacked(0));  // c is not in a kept shard
    stream.Submit(0, samples_of(0));     // a, b ignored: shard 0 holds them
    stream.Submit(1, samples_of(1));
    const PackReport report = stream.Finish();
    EXPECT_EQ(report.shards_kept, 1u);
    EXPECT_EQ(report.shards_written, 1u);
  }
  EXPECT_EQ(records::ReadShardIndex(resumed / "shards" / "index.json"),
            records::ReadShardIndex(one / "shards" / "index.json"));
  EXPECT_EQ(ReadFileBytes(resumed / "shards" / "manifest.json"),
            ReadFileBytes(one / "shards" / "manifest.json"));
}

TEST(ShardStreamTest, PartitionShardsCarryThePartitionInTheName) {
  const auto out = testing::MakeTempDir("stream");
  ShardOptions options;
  options.partition = {1, 4};
  ShardStream stream(out, out, options, {{"a"}}, {0}, {});
  stream.Submit(0, {Sample("a", 10)});
  stream.Finish();
  EXPECT_TRUE(std::filesystem::exists(out / "shards" / "all-p1-000000.tar"));
  const records::ShardManifest m = records::ReadShardManifest(out / "shards" / "manifest.json");
  EXPECT_EQ(m.partition_index, 1);
  EXPECT_EQ(m.partition_count, 4);
}

}  // namespace
}  // namespace bev::pipeline
