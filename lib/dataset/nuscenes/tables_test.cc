#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "dataset/class_tables.h"
#include "core/input_error.h"
#include "dataset/nuscenes/categories.h"
#include "dataset/nuscenes/json_records.h"
#include "dataset/nuscenes/token.h"
#include "testing/testing.h"

namespace bev::dataset::nuscenes {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

TEST(TokenTest, HexRoundTripsAndRejectsNonTokens) {
  const std::string hex = "ca9a282c9e77460f8360f564131a8af5";
  const std::optional<Token> token = Token::FromHex(hex);
  ASSERT_TRUE(token.has_value());
  EXPECT_EQ(token->hi, 0xca9a282c9e77460fULL);
  EXPECT_EQ(token->lo, 0x8360f564131a8af5ULL);
  EXPECT_EQ(token->Hex(), hex);
  EXPECT_FALSE(Token::FromHex("CA9A282C9E77460F8360F564131A8AF5"));  // not lowercase
  EXPECT_FALSE(Token::FromHex(hex.substr(1)));
  EXPECT_FALSE(Token::FromHex(hex + "0"));
  EXPECT_FALSE(Token::FromHex("ca9a282c9e77460f8360f564131a8afg"));
  EXPECT_FALSE(Token::FromHex(std::string(32, '0')));  // reserved null token
  EXPECT_EQ(Token{}.Hex(), "");
}

// Every byte value at every position of a token, against the definition:
// accepted only for a lowercase hex digit, and then the digits' value (each
// nibble read on its own).
TEST(TokenTest, EveryByteAtEveryPositionAgainstTheDigitsValue) {
  const std::string base = "0123456789abcdeffedcba9876543210";
  for (int position = 0; position < 32; ++position) {
    for (int byte = 0; byte < 256; ++byte) {
      std::string text = base;
      text[position] = static_cast<char>(byte);
      const bool is_digit = (byte >= '0' && byte <= '9') || (byte >= 'a' && byte <= 'f');
      const std::optional<Token> token = Token::FromHex(text);
      ASSERT_EQ(token.has_value(), is_digit) << "byte " << byte << " at " << position;
      if (!is_digit) continue;
      std::uint64_t hi = 0, lo = 0;
      for (int i = 0; i < 32; ++i) {
        const char c = text[i];
        const std::uint64_t nibble = c <= '9' ? c - '0' : c - 'a' + 10;
        std::uint64_t& half = i < 16 ? hi : lo;
        half = half * 16 + nibble;
      }
      ASSERT_EQ(token->hi, hi) << text;
      ASSERT_EQ(token->lo, lo) << text;
    }
  }
  // Two bad bytes whose sum with the range offsets would carry between bytes.
  EXPECT_FALSE(Token::FromHex("\xff\xff" "23456789abcdeffedcba9876543210"));
  EXPECT_FALSE(Token::FromHex("0123456789abcde\x80\x7f" "edcba9876543210"));
}

TEST(TokenIndexTest, FindsEveryInsertedTokenAndRejectsDuplicates) {
  std::mt19937_64 rng(42);
  std::vector<Token> tokens(20000);
  for (Token& t : tokens) t = Token{rng() | 1, rng()};
  TokenIndex index;  // starts empty: exercises growth
  for (std::size_t i = 0; i < tokens.size(); ++i)
    ASSERT_TRUE(index.Insert(tokens[i], static_cast<Index>(i)));
  EXPECT_EQ(index.size(), tokens.size());
  for (std::size_t i = 0; i < tokens.size(); ++i) ASSERT_EQ(index.Find(tokens[i]), i);
  EXPECT_FALSE(index.Insert(tokens[7], 99));
  EXPECT_EQ(index.Find(tokens[7]), 7u);
  EXPECT_EQ(index.Find(Token{12345, 678}), kNone);
  EXPECT_EQ(index.Find(Token{}), kNone);
}

// The chunked reader must give the same records at any chunk size, whatever
// the records hold (braces and quotes inside strings, escapes, nesting).
TEST(ForEachRecordTest, AnyChunkSizeYieldsTheSameRecords) {
  const std::string text =
      "  [\n"
      R"({"token": "a", "text": "brace } and { and ] [", "n": 1},)" "\n"
      R"({"token": "b", "text": "quote \" and backslash \\", "n": 2, "nested": {"x": [1, {"y": 2}]}},)"
      R"({"token": "c", "text": "", "n": 3}, {"token": "d", "text": "\\\"}", "n": -4}  ] )"
      "\n";
  const fs::path path = testing::MakeTempDir("nusc-json") / "table.json";
  std::ofstream(path) << text;
  const json oracle = json::parse(text);

  for (std::size_t chunk = 1; chunk <= text.size() + 1; ++chunk) {
    SCOPED_TRACE("chunk " + std::to_string(chunk));
    std::vector<std::pair<std::string, std::int64_t>> seen;
    internal::ForEachRecord(
        path,
        [&](simdjson::ondemand::object& object, const internal::RecordContext& where) {
          EXPECT_EQ(where.record, seen.size());
          std::string text_value;
          std::int64_t n = 0;
          for (simdjson::ondemand::field field : object) {
            const std::string_view key = field.unescaped_key();
            simdjson::ondemand::value value = field.value();
            if (key == "text") text_value = internal::GetString(value, where, "text");
            if (key == "n") n = internal::GetInt64(value, where, "n");
          }
          seen.emplace_back(text_value, n);
        },
        chunk);
    ASSERT_EQ(seen.size(), oracle.size());
    for (std::size_t i = 0; i < seen.size(); ++i) {
      EXPECT_EQ(seen[i].first, oracle[i]["text"].get<std::string>());
      EXPECT_EQ(seen[i].second, oracle[i]["n"].get<std::int64_t>());
    }
  }
}

// Long stretches between the bytes the scanner acts on (it skips them 16
// at a time), ending at every offset within a 16-byte step: the records'
// nesting and count still come out right at any chunk size.
TEST(ForEachRecordTest, LongStretchesBetweenBracketsAtEveryOffset) {
  std::string text = "[";
  for (int k = 0; k < 40; ++k) {
    const std::string pad(k, ' ');
    if (k > 0) text += ",";
    text += "{\"n\":" + pad + std::to_string(1000000 + k) + pad + ",\"a\":" + pad + "[" + pad + "1.25" + pad +
            ",{\"y\":" + pad + "-2e3" + pad + "}" + pad + "]" + pad + "}";
  }
  text += "]";
  const fs::path path = testing::MakeTempDir("nusc-json") / "table.json";
  std::ofstream(path) << text;
  const json oracle = json::parse(text);
  for (const std::size_t chunk : {std::size_t{1}, std::size_t{7}, std::size_t{16}, std::size_t{17},
                                  text.size() + 1}) {
    SCOPED_TRACE("chunk " + std::to_string(chunk));
    std::vector<std::int64_t> seen;
    internal::ForEachRecord(
        path,
        [&](simdjson::ondemand::object& object, const internal::RecordContext& where) {
          EXPECT_EQ(where.record, seen.size());
          for (simdjson::ondemand::field field : object)
            if (field.unescaped_key().value() == "n") seen.push_back(internal::GetInt64(field.value(), where, "n"));
        },
        chunk);
    ASSERT_EQ(seen.size(), oracle.size());
    for (std::size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], oracle[i]["n"].get<std::int64_t>());
  }
}

TEST(ForEachRecordTest, RejectsNonArraysScalarsAndTrailingContent) {
  const fs::path dir = testing::MakeTempDir("nusc-json");
  const auto run = [&](const std::string& text) {
    std::ofstream(dir / "t.json", std::ios::trunc) << text;
    internal::ForEachRecord(dir / "t.json", [](simdjson::ondemand::object&,
                                                const internal::RecordContext&) {});
  };
  EXPECT_NO_THROW(run("[]"));
  EXPECT_THROW(run(""), InputError);
  EXPECT_THROW(run("{\"a\": 1}"), InputError);
  EXPECT_THROW(run("[{\"a\": 1}, 5]"), InputError);
  EXPECT_THROW(run("[{\"a\": 1}] x"), InputError);
  EXPECT_THROW(run("[{\"a\": 1}"), InputError);
  EXPECT_THROW(run("[{\"a\": \"unterminated}]"), InputError);
}

// Found by review while writing fuzz_nuscenes_records and reproduced through
// its chunked-vs-whole check (fuzz/README.md): with small chunks the scanner
// skipped any run of commas between records, so "[{},,{}]" and "[{}{}]" were
// accepted in chunks and rejected whole. Separators are now checked at any
// chunk size.
TEST(ForEachRecordTest, SeparatorsAreCheckedAtAnyChunkSize) {
  const fs::path path = testing::MakeTempDir("nusc-json") / "t.json";
  const auto records = [&](const std::string& text, std::size_t chunk) {
    std::ofstream(path, std::ios::trunc) << text;
    std::size_t count = 0;
    internal::ForEachRecord(
        path, [&](simdjson::ondemand::object&, const internal::RecordContext&) { ++count; },
        chunk);
    return count;
  };
  for (const std::size_t chunk : {std::size_t{1}, std::size_t{3}, std::size_t{32} << 20}) {
    SCOPED_TRACE("chunk " + std::to_string(chunk));
    EXPECT_EQ(records("[{},{}]", chunk), 2u);
    EXPECT_EQ(records(" [ {} , {\"a\": [1, {}]} ]\n", chunk), 2u);
    EXPECT_EQ(records("[ ]", chunk), 0u);
    for (const char* bad : {"[{},,{}]", "[{}{}]", "[,{}]", "[{},]", "[,]", "[{} {}]"})
      EXPECT_THROW(records(bad, chunk), InputError) << bad;
  }
}

TEST(CategoryTest, DetectionBenchmarkMapping) {
  // Expected indices are the ones the task statement lists for kNuScenesClasses.
  const std::vector<std::pair<std::string, int>> cases = {
      {"vehicle.car", 4},
      {"vehicle.truck", 5},
      {"vehicle.bus.bendy", 6},
      {"vehicle.bus.rigid", 6},
      {"vehicle.trailer", 7},
      {"vehicle.construction", 8},
      {"human.pedestrian.adult", 9},
      {"human.pedestrian.child", 9},
      {"human.pedestrian.construction_worker", 9},
      {"human.pedestrian.police_officer", 9},
      {"vehicle.motorcycle", 10},
      {"vehicle.bicycle", 11},
      {"movable_object.trafficcone", 12},
      {"movable_object.barrier", 13},
      {"animal", -1},
      {"movable_object.debris", -1},
      {"movable_object.pushable_pullable", -1},
      {"static_object.bicycle_rack", -1},
      {"human.pedestrian.personal_mobility", -1},
      {"human.pedestrian.stroller", -1},
      {"human.pedestrian.wheelchair", -1},
      {"vehicle.emergency.ambulance", -1},
      {"vehicle.emergency.police", -1},
      {"vehicle", -1},
      {"", -1},
  };
  for (const auto& [name, index] : cases) EXPECT_EQ(DetectionClassIndex(name), index) << name;
  EXPECT_EQ(kNuScenesClasses.names[static_cast<std::size_t>(DetectionClassIndex("vehicle.car"))],
            "car");
}

}  // namespace
}  // namespace bev::dataset::nuscenes
