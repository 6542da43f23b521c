#include "imageio/rle_deflate.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <random>
#include <stdexcept>
#include <string>

namespace bev::imageio {
namespace {

// zlib itself, as libpng drives it for labels: level 6, Z_RLE, memLevel 8,
// a raw 32 KB-window stream, all input in one Z_FINISH call.
std::vector<std::uint8_t> ZlibRle(const std::vector<std::uint8_t>& data, int level = 6) {
  z_stream stream{};
  if (deflateInit2(&stream, level, Z_DEFLATED, -15, 8, Z_RLE) != Z_OK)
    throw std::runtime_error("deflateInit2");
  std::vector<std::uint8_t> out(deflateBound(&stream, data.size()) + 16);
  stream.next_in = const_cast<std::uint8_t*>(data.data());
  stream.avail_in = static_cast<uInt>(data.size());
  stream.next_out = out.data();
  stream.avail_out = static_cast<uInt>(out.size());
  const int status = deflate(&stream, Z_FINISH);
  out.resize(stream.total_out);
  deflateEnd(&stream);
  if (status != Z_STREAM_END) throw std::runtime_error("deflate did not finish");
  return out;
}

std::vector<std::uint8_t> Ours(const std::vector<std::uint8_t>& data) {
  std::vector<std::uint8_t> out = {0xAB};  // appends after what is there
  DeflateRleLikeZlib(data, &out);
  EXPECT_EQ(out[0], 0xAB);
  return {out.begin() + 1, out.end()};
}

std::vector<std::uint8_t> Inflate(const std::vector<std::uint8_t>& deflated, std::size_t size) {
  z_stream stream{};
  inflateInit2(&stream, -15);
  std::vector<std::uint8_t> out(size + 1);
  stream.next_in = const_cast<std::uint8_t*>(deflated.data());
  stream.avail_in = static_cast<uInt>(deflated.size());
  stream.next_out = out.data();
  stream.avail_out = static_cast<uInt>(out.size());
  const int status = inflate(&stream, Z_FINISH);
  out.resize(stream.total_out);
  inflateEnd(&stream);
  EXPECT_EQ(status, Z_STREAM_END);
  return out;
}

void ExpectZlibsBytes(const std::vector<std::uint8_t>& data, const std::string& what) {
  const std::vector<std::uint8_t> ours = Ours(data);
  const std::vector<std::uint8_t> zlib = ZlibRle(data);
  // The first differing byte, not two dumps.
  const auto differ = std::mismatch(ours.begin(), ours.end(), zlib.begin(), zlib.end());
  ASSERT_TRUE(ours == zlib) << what << ", " << data.size() << " bytes: " << ours.size() << " against zlib's "
                            << zlib.size() << ", first difference at byte " << (differ.first - ours.begin());
  ASSERT_EQ(Inflate(ours, data.size()), data) << what;
}

// Runs of random values with lengths drawn from a geometric law of the
// given mean: from noise (mean ~1) to long flat stretches.
std::vector<std::uint8_t> Runs(std::size_t size, double mean_run, int alphabet, unsigned seed) {
  std::mt19937 rng(seed);
  std::geometric_distribution<int> run(1.0 / mean_run);
  std::vector<std::uint8_t> data;
  data.reserve(size);
  while (data.size() < size) {
    const auto value = static_cast<std::uint8_t>(rng() % alphabet);
    data.insert(data.end(), std::min<std::size_t>(1 + run(rng), size - data.size()), value);
  }
  return data;
}

TEST(RleDeflateTest, EveryShortBinaryStringGivesZlibsBytes) {
  ExpectZlibsBytes({}, "empty");
  for (int length = 1; length <= 10; ++length)
    for (int bits = 0; bits < (1 << length); ++bits) {
      std::vector<std::uint8_t> data(length);
      for (int i = 0; i < length; ++i) data[i] = static_cast<std::uint8_t>((bits >> i) & 1);
      ExpectZlibsBytes(data, "pattern " + std::to_string(bits));
    }
}

// A run of every length up to past 258 (two matches), in the middle and cut
// off by the end of the input, where zlib clamps the match to what is left.
TEST(RleDeflateTest, RunsOfEveryLengthMidStreamAndAtTheEnd) {
  for (std::size_t run = 0; run <= 520; ++run) {
    std::vector<std::uint8_t> data = Runs(300, 1.5, 200, static_cast<unsigned>(run));
    data.insert(data.end(), run, data.back());
    ExpectZlibsBytes(data, "run at the end " + std::to_string(run));
    data.push_back(static_cast<std::uint8_t>(data.back() + 1));
    data.insert(data.end(), 100, 7);
    ExpectZlibsBytes(data, "run mid-stream " + std::to_string(run));
  }
}

// Incompressible data (stored blocks), flat data (a block spanning the 32 KB
// window slides), and everything between, at sizes around the 64 KB window
// where zlib slides it.
TEST(RleDeflateTest, RandomRunsOfEveryDensityGiveZlibsBytes) {
  const std::size_t sizes[] = {1000, 16383, 16384, 65274, 65536, 65537, 65800, 78596, 200000};
  const double means[] = {1.0, 1.2, 2.0, 4.0, 30.0, 300.0, 5000.0};
  const int alphabets[] = {2, 3, 16, 256};
  unsigned seed = 1;
  for (std::size_t size : sizes)
    for (double mean : means)
      for (int alphabet : alphabets)
        ExpectZlibsBytes(Runs(size, mean, alphabet, seed++),
                         "mean run " + std::to_string(mean) + ", alphabet " + std::to_string(alphabet));
  ExpectZlibsBytes(std::vector<std::uint8_t>(1 << 20, 0), "a megabyte of zeros");
}

// Exactly one, two and three blocks' worth of symbols (16 383 each): the last
// block is then empty, only its end code.
TEST(RleDeflateTest, BlockBoundariesAtTheEndOfTheInput) {
  for (std::size_t symbols : {16382u, 16383u, 16384u, 32766u, 49149u}) {
    std::vector<std::uint8_t> data(symbols);
    std::mt19937 rng(static_cast<unsigned>(symbols));
    for (std::size_t i = 0; i < symbols; ++i)  // no two neighbours equal: one literal a byte
      data[i] = static_cast<std::uint8_t>(i == 0 ? 0 : (data[i - 1] + 1 + rng() % 3) % 5);
    ExpectZlibsBytes(data, std::to_string(symbols) + " literals");
    data.insert(data.end(), 258, data.back());  // and a last match on top
    ExpectZlibsBytes(data, std::to_string(symbols) + " literals and a match");
  }
}

// Byte frequencies 1, 2, 3, 5, 8 ... (Fibonacci) beside the end code's 1 make
// a Huffman tree one level deeper per value, 18 values past deflate's 15
// bits: zlib's length-limiting repair must be matched.
TEST(RleDeflateTest, CodesLongerThanFifteenBitsAreRepairedAsZlibDoes) {
  std::vector<int> left;  // per value, occurrences still to place
  for (int a = 1, b = 2; left.size() < 18; std::swap(a, b), b += a) left.push_back(a);
  // The most frequent value unlike the previous byte each time: no two
  // neighbours equal (no match), every count exact; 10 944 literals, one block.
  std::vector<std::uint8_t> data;
  int previous = -1;
  for (;;) {
    int pick = -1;
    for (int v = 0; v < static_cast<int>(left.size()); ++v)
      if (v != previous && left[v] > 0 && (pick < 0 || left[v] > left[pick])) pick = v;
    if (pick < 0) break;
    --left[pick];
    data.push_back(static_cast<std::uint8_t>(pick * 13));
    previous = pick;
  }
  ASSERT_EQ(data.size(), 10944u);
  ExpectZlibsBytes(data, "Fibonacci frequencies");
}

// zlib's Z_RLE does not depend on the level (1-9); the labels use 6.
TEST(RleDeflateTest, LevelDoesNotChangeZlibsRleBytes) {
  const std::vector<std::uint8_t> data = Runs(70000, 3.0, 16, 99);
  for (int level = 1; level <= 9; ++level) EXPECT_EQ(Ours(data), ZlibRle(data, level)) << level;
}

}  // namespace
}  // namespace bev::imageio
