#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <string>
#include <string_view>

#include "core/files.h"
#include "core/input_error.h"
#include "records/class_stats.h"
#include "records/label_png.h"
#include "records/labels_json.h"
#include "records/md5.h"
#include "records/shard_manifest.h"
#include "records/tar_shards.h"
#include "testing/testing.h"

namespace bev::records {
namespace {

std::vector<std::uint8_t> Bytes(std::string_view text) { return {text.begin(), text.end()}; }

// RFC 1321 appendix A.5 test suite.
TEST(Md5Test, MatchesRfc1321Vectors) {
  EXPECT_EQ(Md5Hex(Bytes("")), "d41d8cd98f00b204e9800998ecf8427e");
  EXPECT_EQ(Md5Hex(Bytes("a")), "0cc175b9c0f1b6a831c399e269772661");
  EXPECT_EQ(Md5Hex(Bytes("abc")), "900150983cd24fb0d6963f7d28e17f72");
  EXPECT_EQ(Md5Hex(Bytes("message digest")), "f96b697d7cb7938d525a2f31aaf161d0");
  EXPECT_EQ(Md5Hex(Bytes("abcdefghijklmnopqrstuvwxyz")), "c3fcd3d76192e4007dfb496cca67e13b");
  EXPECT_EQ(Md5Hex(Bytes("12345678901234567890123456789012345678901234567890123456789012345678901234567890")),
            "57edf4a22be3c955ac49da2e2107b67a");
}

TEST(Md5Test, ChunkedUpdatesEqualOneShot) {
  std::vector<std::uint8_t> data(1000);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<std::uint8_t>(i * 7 + 3);
  Md5 md5;
  for (std::size_t i = 0; i < data.size(); i += 37)
    md5.Update({data.data() + i, std::min<std::size_t>(37, data.size() - i)});
  EXPECT_EQ(md5.FinishHex(), Md5Hex(data));
}

TEST(TarShardsTest, SampleBytesCountHeadersAndPadding) {
  const std::uint64_t sizes[] = {0, 1, 512, 513};
  // 4 headers + data blocks 0 + 1 + 1 + 2.
  EXPECT_EQ(TarSampleBytes(sizes), 4 * 512 + 4 * 512u);
}

// The first sample index of each shard the cutter opens over `sample_bytes`.
std::vector<std::size_t> ShardStarts(std::span<const std::uint64_t> sample_bytes,
                                     const ShardLimits& limits) {
  ShardCutter cutter(limits);
  std::vector<std::size_t> starts;
  for (std::size_t i = 0; i < sample_bytes.size(); ++i)
    if (cutter.StartsShard(sample_bytes[i])) starts.push_back(i);
  return starts;
}

TEST(TarShardsTest, CutterClosesAtCountAndBytes) {
  const std::uint64_t five[] = {1024, 1024, 1024, 1024, 1024};
  EXPECT_EQ(ShardStarts(five, {.max_samples = 2, .max_bytes = 1'000'000}),
            (std::vector<std::size_t>{0, 2, 4}));
  // 1024 end marker + 3 samples = 4096 fits; a 4th would make 5120 > 4096.
  EXPECT_EQ(ShardStarts(five, {.max_samples = 100, .max_bytes = 4096}),
            (std::vector<std::size_t>{0, 3}));
  // A sample bigger than the limit still gets its own shard.
  const std::uint64_t big[] = {10'000, 512};
  EXPECT_EQ(ShardStarts(big, {.max_samples = 100, .max_bytes = 2048}),
            (std::vector<std::size_t>{0, 1}));
}

std::vector<ShardSample> TwoSamples() {
  std::vector<std::uint8_t> png(700);
  for (std::size_t i = 0; i < png.size(); ++i) png[i] = static_cast<std::uint8_t>(i);
  return {{"aaaa", {{"labels.png", png}, {"json", Bytes("{\"k\": 1}")}}},
          {"bbbb", {{"labels.png", Bytes("xy")}, {"json", Bytes("{}")}}}};
}

TEST(TarShardsTest, WritesPredictableDeterministicUstar) {
  const auto dir = testing::MakeTempDir("shards");
  const auto samples = TwoSamples();
  const ShardEntry entry = WriteTarShard(dir / "t-000000.tar", samples.size(),
                                         [&](std::size_t i) { return samples[i]; });
  const std::uint64_t a[] = {700, 8};
  const std::uint64_t b[] = {2, 2};
  const std::uint64_t expected_size = TarSampleBytes(a) + TarSampleBytes(b) + kTarEndBytes;
  EXPECT_EQ(entry.filesize, expected_size);
  EXPECT_EQ(std::filesystem::file_size(dir / "t-000000.tar"), expected_size);
  EXPECT_EQ(entry.url, "t-000000.tar");
  EXPECT_EQ(entry.nsamples, 2u);
  const std::vector<std::uint8_t> bytes = ReadFileBytes(dir / "t-000000.tar");
  EXPECT_EQ(entry.md5sum, Md5Hex(bytes));
  EXPECT_EQ(FileMd5(dir / "t-000000.tar"), entry.md5sum);
  // ustar header fields (POSIX offsets): name 0, mode 100, uid 108, mtime 136, magic 257;
  // libarchive writes octal numbers space-terminated, as POSIX allows.
  EXPECT_STREQ(reinterpret_cast<const char*>(bytes.data()), "aaaa.labels.png");
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(bytes.data() + 100), 7), "000644 ");
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(bytes.data() + 108), 7), "000000 ");
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(bytes.data() + 136), 11), "00000000000");
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(bytes.data() + 257), 5), "ustar");
  // Data follows its header; the 700-byte member pads to 1024.
  EXPECT_EQ(bytes[512 + 699], 699 % 256);
  EXPECT_STREQ(reinterpret_cast<const char*>(bytes.data() + 512 + 1024), "aaaa.json");

  const ShardEntry again = WriteTarShard(dir / "u.tar", samples.size(),
                                         [&](std::size_t i) { return samples[i]; });
  EXPECT_EQ(ReadFileBytes(dir / "u.tar"), bytes);
  EXPECT_EQ(again.md5sum, entry.md5sum);
}

TEST(TarShardsTest, ReadsBackSamplesByKey) {
  const auto dir = testing::MakeTempDir("shards");
  const auto samples = TwoSamples();
  WriteTarShard(dir / "s.tar", samples.size(), [&](std::size_t i) { return samples[i]; });
  const std::vector<ShardSample> read = GroupTarSamples(dir / "s.tar", ReadTar(dir / "s.tar"));
  ASSERT_EQ(read.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(read[i].key, samples[i].key);
    ASSERT_EQ(read[i].members.size(), 2u);
    for (std::size_t m = 0; m < 2; ++m) {
      EXPECT_EQ(read[i].members[m].suffix, samples[i].members[m].suffix);
      EXPECT_EQ(read[i].members[m].bytes, samples[i].members[m].bytes);
    }
  }
}

TEST(TarShardsTest, RejectsKeysWithDotsAndLongNames) {
  const auto dir = testing::MakeTempDir("shards");
  const ShardSample dotted{"a.b", {{"json", Bytes("{}")}}};
  EXPECT_THROW(WriteTarShard(dir / "x.tar", 1, [&](std::size_t) { return dotted; }),
               std::invalid_argument);
  const ShardSample long_key{std::string(95, 'k'), {{"labels.png", Bytes("x")}}};
  EXPECT_THROW(WriteTarShard(dir / "y.tar", 1, [&](std::size_t) { return long_key; }),
               std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.tar"));
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    ADD_FAILURE() << "left behind: " << entry.path();
}

TEST(TarShardsTest, CorruptTarNamesTheFile) {
  const auto dir = testing::MakeTempDir("shards");
  WriteFileAtomic(dir / "bad.tar", std::string(700, 'z'));
  try {
    ReadTar(dir / "bad.tar");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.tar"), std::string::npos) << e.what();
  }
}

// Fuzz finding (fuzz/README.md): a member header whose size field claims
// 2 GiB (octal 20000000666) in a 512-byte file made ReadTar allocate the
// 2 GiB before reading. The fuzzer's header block, byte for byte (all other
// bytes are zero, the checksum is its own): refused from the size alone.
TEST(TarShardsTest, MemberSizeBeyondTheFileIsAnInputError) {
  std::string header(512, '\0');
  const auto put = [&header](std::size_t offset, std::string_view text) {
    header.replace(offset, text.size(), text);
  };
  put(0, "11c603c11f42f97433ec18d5c7a70491.labels.png");
  put(100, std::string_view("000644 \0" "000000 \0" "000000 \0" "20000000666 " "00000000000 "
                            "015276\0 0", 57));
  put(257, std::string_view("ustar\0" "00", 8));
  put(329, std::string_view("000000 \0" "000000 ", 15));
  const auto dir = testing::MakeTempDir("shards");
  WriteFileAtomic(dir / "forged.tar", header);
  try {
    ReadTar(dir / "forged.tar");
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("forged.tar"), std::string::npos) << message;
    EXPECT_NE(message.find("declares 2147484086 bytes, more than the whole archive (512)"),
              std::string::npos)
        << message;
  }
}

TEST(TarShardsTest, IndexRoundTripsWithWidsKeys) {
  const auto dir = testing::MakeTempDir("shards");
  const std::vector<ShardEntry> shards = {{"all-000000.tar", 3, 4096, "abc"},
                                          {"all-000001.tar", 1, 2048, "def"}};
  const std::string text = ShardIndexJson("all", shards);
  EXPECT_NE(text.find("\"__kind__\": \"wids-shard-index-v1\""), std::string::npos);
  EXPECT_NE(text.find("\"wids_version\": 1"), std::string::npos);
  WriteFileAtomic(dir / "index.json", text);
  EXPECT_EQ(ReadShardIndex(dir / "index.json"), shards);
}

ShardManifest PartManifest(int index, int count, std::vector<std::pair<std::string, std::size_t>> groups) {
  ShardManifest m;
  m.dataset = "nuscenes";
  m.dataset_version = "v1.0-mini";
  m.semantics = "bevforge";
  m.tool_version = "t";
  m.split = "all";
  m.partition_index = index;
  m.partition_count = count;
  m.partition_rule = "round-robin";
  m.num_groups_total = 3;
  for (const auto& [name, g] : groups) m.groups.push_back({name, g});
  return m;
}

// Writes a partition dir holding one shard with one sample per (key, group).
void WritePart(const std::filesystem::path& dir, ShardManifest m,
               const std::vector<std::pair<std::string, std::size_t>>& keys) {
  WriteFileAtomic(dir / "labels.json", std::string("{\"same\": true}\n"));
  const std::string url = "all-p" + std::to_string(m.partition_index) + "-000000.tar";
  const ShardEntry entry = WriteTarShard(dir / "shards" / url, keys.size(), [&](std::size_t i) {
    return ShardSample{keys[i].first, {{"json", Bytes("{\"key\": \"" + keys[i].first + "\"}")}}};
  });
  m.shards = {entry};
  for (const auto& [key, group] : keys) m.samples.push_back({key, 0, group});
  m.expected_samples = keys.size();
  WriteFileAtomic(dir / "shards" / "manifest.json", ShardManifestJson(m));
}

// Fuzz finding (fuzz/README.md): a "__kind__" (or the manifest's "format")
// that is not a string made nlohmann's value() throw type_error, which
// escaped as exit 1. The first input is the fuzzer's.
TEST(TarShardsTest, NonStringKindIsAnInputError) {
  const auto dir = testing::MakeTempDir("shards");
  WriteFileAtomic(dir / "index.json",
                  std::string("{\n  \"__kind__\": [\n    2, \n{\n     }\n  ]\n}\n"));
  EXPECT_THROW(ReadShardIndex(dir / "index.json"), InputError);
  WriteFileAtomic(dir / "manifest.json", std::string(R"({"format": {"a": 1}})"));
  EXPECT_THROW(ReadShardManifest(dir / "manifest.json"), InputError);
}

TEST(ShardManifestTest, RoundTrips) {
  const auto dir = testing::MakeTempDir("manifest");
  WritePart(dir, PartManifest(1, 2, {{"scene-b", 1}}), {{"k1", 1}, {"k2", 1}});
  const ShardManifest m = ReadShardManifest(dir / "shards" / "manifest.json");
  EXPECT_EQ(m.partition_index, 1);
  EXPECT_EQ(m.partition_count, 2);
  ASSERT_EQ(m.samples.size(), 2u);
  EXPECT_EQ(m.samples[1].key, "k2");
  EXPECT_EQ(m.groups[0].name, "scene-b");
  EXPECT_TRUE(m.complete());
  EXPECT_EQ(m.shards[0].md5sum, FileMd5(dir / "shards" / m.shards[0].url));
}

TEST(ShardManifestTest, MergeOrdersByGroupAndLinksShards) {
  const auto root = testing::MakeTempDir("merge");
  WritePart(root / "p0", PartManifest(0, 2, {{"s0", 0}, {"s2", 2}}), {{"a0", 0}, {"c0", 2}, {"c1", 2}});
  WritePart(root / "p1", PartManifest(1, 2, {{"s1", 1}}), {{"b0", 1}, {"b1", 1}});
  const MergeReport report = MergeShardSets(root / "out", {root / "p1", root / "p0"});
  EXPECT_EQ(report.partitions, 2u);
  EXPECT_EQ(report.shards, 2u);
  EXPECT_EQ(report.samples, 5u);
  const ShardManifest merged = ReadShardManifest(root / "out" / "shards" / "manifest.json");
  std::vector<std::string> keys;
  for (const auto& s : merged.samples) keys.push_back(s.key);
  EXPECT_EQ(keys, (std::vector<std::string>{"a0", "b0", "b1", "c0", "c1"}));
  EXPECT_EQ(merged.shards[merged.samples[1].shard].url, "all-p1-000000.tar");
  EXPECT_EQ(ReadShardIndex(root / "out" / "shards" / "index.json").size(), 2u);
  EXPECT_EQ(ReadFileBytes(root / "out" / "shards" / "all-p0-000000.tar"),
            ReadFileBytes(root / "p0" / "shards" / "all-p0-000000.tar"));
}

std::string MergeError(const std::filesystem::path& out, const std::vector<std::filesystem::path>& parts) {
  try {
    MergeShardSets(out, parts);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ShardManifestTest, MergeFailsOnGapsAndDuplicates) {
  const auto root = testing::MakeTempDir("merge");
  WritePart(root / "p0", PartManifest(0, 2, {{"s0", 0}, {"s2", 2}}), {{"a0", 0}, {"c0", 2}});
  WritePart(root / "p1", PartManifest(1, 2, {{"s1", 1}}), {{"b0", 1}});
  WritePart(root / "p1dup", PartManifest(1, 2, {{"s1", 1}}), {{"b0", 1}});
  WritePart(root / "p1key", PartManifest(1, 2, {{"s1", 1}}), {{"a0", 1}});
  EXPECT_NE(MergeError(root / "o1", {root / "p0"}).find("partition 1 of 2 not given"), std::string::npos);
  EXPECT_NE(MergeError(root / "o2", {root / "p0", root / "p1", root / "p1dup"}).find("given twice"),
            std::string::npos);
  EXPECT_NE(MergeError(root / "o3", {root / "p0", root / "p1key"}).find("key 'a0' duplicated"),
            std::string::npos);
  ShardManifest failed = PartManifest(1, 2, {{"s1", 1}});
  failed.missing = {"b9"};
  WritePart(root / "p1fail", failed, {{"b0", 1}});
  EXPECT_NE(MergeError(root / "o4", {root / "p0", root / "p1fail"}).find("'b9'"), std::string::npos);
  // Group 1 claimed by nobody: partition 1 labelled group 2 twice over.
  WritePart(root / "p1gap", PartManifest(1, 2, {{"s2", 2}}), {{"z0", 2}});
  EXPECT_NE(MergeError(root / "o5", {root / "p0", root / "p1gap"}).find("group 's2'"), std::string::npos);
}

TEST(ClassStatsTest, CountsVisibleCellsOnly) {
  // 2 classes, bit 2 = INVALID. Cells: {0}, {0,1}, {1}, {}, {0|INVALID}, {INVALID}.
  const std::vector<std::uint64_t> label = {1, 3, 2, 0, 1 | 4, 4};
  ClassCounts counts;
  counts.class_names = {"a", "b"};
  AddLabel(label, &counts);
  EXPECT_EQ(counts.visible_cells, 4u);
  EXPECT_EQ(counts.positive, (std::vector<std::uint64_t>{2, 2}));
  const ClassStats stats = ComputeClassStats(counts);
  EXPECT_DOUBLE_EQ(stats.frequency[0], 0.5);
  EXPECT_DOUBLE_EQ(stats.weight[0], std::sqrt(2.0));
  EXPECT_EQ(ClassStatsYaml(stats).substr(ClassStatsYaml(stats).find("class_weights")),
            "class_weights: [1.41421, 1.41421]\nprior: [0.5, 0.5]\n");
}

TEST(ClassStatsTest, AbsentClassGetsZeroWeight) {
  ClassCounts counts;
  counts.class_names = {"a", "b"};
  const std::vector<std::uint64_t> label = {1, 0, 0, 0};
  AddLabel(label, &counts);
  const ClassStats stats = ComputeClassStats(counts);
  EXPECT_DOUBLE_EQ(stats.frequency[0], 0.25);
  EXPECT_DOUBLE_EQ(stats.weight[0], 2.0);
  EXPECT_EQ(stats.weight[1], 0.0);
}

TEST(ClassStatsTest, PngDirAndShardsGiveTheSameCounts) {
  const auto dir = testing::MakeTempDir("stats");
  const GridSpec grid{.x_min_m = 0, .z_min_m = 0, .resolution_m = 1, .rows = 2, .cols = 2};
  LabelSetDescription description;
  description.grid = grid;
  for (int k = 0; k < 8; ++k)  // 8 classes, INVALID = bit 8
    description.layers.layers.push_back({"class" + std::to_string(k), {.boxes = {"x"}}});
  WriteLabelSetJson(dir / "labels.json", description);
  LabelBits a(grid), b(grid);
  const std::uint16_t va[] = {1, 1 | 2, 256, 0};
  const std::uint16_t vb[] = {2, 256 | 1, 256, 128};
  std::copy(std::begin(va), std::end(va), a.data());
  std::copy(std::begin(vb), std::end(vb), b.data());
  WriteLabelPng(dir / "a.png", a);  // the PNG layout: <out>/<key>.png
  WriteLabelPng(dir / "b.png", b);
  bool from_shards = true;
  const ClassCounts png_counts = CountOutputDir(dir, &from_shards);
  EXPECT_FALSE(from_shards);
  EXPECT_EQ(png_counts.labels, 2u);
  EXPECT_EQ(png_counts.visible_cells, 5u);  // 3 of a, 2 of b
  EXPECT_EQ(png_counts.positive[0], 2u);    // a: cells 0, 1
  EXPECT_EQ(png_counts.positive[1], 2u);    // a: cell 1, b: cell 0
  EXPECT_EQ(png_counts.positive[7], 1u);    // b: cell 3

  const std::vector<ShardSample> samples = {{"a", {{"labels.png", EncodeLabelPng(a)}}},
                                            {"b", {{"labels.png", EncodeLabelPng(b)}}}};
  ShardManifest m = PartManifest(0, 1, {{"g", 0}});
  m.shards = {WriteTarShard(dir / "shards" / "all-000000.tar", 2, [&](std::size_t i) { return samples[i]; })};
  m.samples = {{"a", 0, 0}, {"b", 0, 0}};
  m.expected_samples = 2;
  WriteFileAtomic(dir / "shards" / "manifest.json", ShardManifestJson(m));
  const ClassCounts shard_counts = CountOutputDir(dir, &from_shards);
  EXPECT_TRUE(from_shards);
  EXPECT_EQ(shard_counts.positive, png_counts.positive);
  EXPECT_EQ(shard_counts.visible_cells, png_counts.visible_cells);
}

// Found by review while writing the fuzz targets and reproduced through them
// (fuzz/README.md): nlohmann's get<std::size_t>() / get<int>() of a float
// such as 1e300 is a plain cast, undefined behaviour (UBSan: "outside the
// range of representable values"), and -1 wrapped to 2^64 - 1. Count fields
// of the manifest, the index and labels.json must be JSON integers in range.
TEST(ShardManifestTest, CountsThatAreNotIntegersInRangeAreInputErrors) {
  const auto dir = testing::MakeTempDir("counts");
  const auto replaced = [](std::string text, const std::string& from, const std::string& to) {
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? text : text.replace(at, from.size(), to);
  };
  const std::string manifest = ShardManifestJson(PartManifest(0, 1, {{"g", 0}}));
  for (const std::string bad : {"1e300", "-1", "1.5", "18446744073709551616"}) {
    WriteFileAtomic(dir / "manifest.json",
                    replaced(manifest, "\"num_groups_total\": 3", "\"num_groups_total\": " + bad));
    EXPECT_THROW(ReadShardManifest(dir / "manifest.json"), InputError) << bad;
  }
  WriteFileAtomic(dir / "manifest.json",
                  replaced(manifest, "\"count\": 1", "\"count\": 4294967297"));
  EXPECT_THROW(ReadShardManifest(dir / "manifest.json"), InputError);

  const ShardEntry shard{"a-000000.tar", 3, 4096, std::string(32, '0')};
  const std::string index = ShardIndexJson("a", {&shard, 1});
  WriteFileAtomic(dir / "index.json", replaced(index, "\"nsamples\": 3", "\"nsamples\": 1e300"));
  EXPECT_THROW(ReadShardIndex(dir / "index.json"), InputError);

  const auto out = testing::MakeTempDir("counts-out");
  WriteFileAtomic(out / "labels.json", std::string(R"({"classes": [{"name": "a", "bit": 0}],)"
                                                   R"( "invalid_bit": 1, "grid": {"x_min_m": 0,)"
                                                   R"( "z_min_m": 0, "resolution_m": 1,)"
                                                   R"( "rows": 1e300, "cols": 2}})"));
  EXPECT_THROW(CountOutputDir(out), InputError);
}

}  // namespace
}  // namespace bev::records
