#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <initializer_list>
#include <span>
#include <string>
#include <string_view>

namespace bev::synth {

// Appends `value` as Python's json module writes a float (repr): the shortest
// digits that round-trip, fixed notation for exponents in [-4, 16) with at
// least one decimal ("1.0"), else "1e-05" / "1.5e+16". nuScenes' tables were
// written by Python, and readers that compare text must see the same shape.
void AppendPythonFloat(double value, std::string* out);

// Streams a JSON file in the layout of `json.dump(..., indent=0)` (every value
// on its own line), so tables of any size need no DOM. Writes to a temp name
// next to `path` and renames on Finish(); a writer destroyed unfinished removes
// its temp file. Throws std::runtime_error on I/O failure.
class JsonStreamWriter {
 public:
  explicit JsonStreamWriter(std::filesystem::path path);
  ~JsonStreamWriter();
  JsonStreamWriter(const JsonStreamWriter&) = delete;
  JsonStreamWriter& operator=(const JsonStreamWriter&) = delete;

  // Structure. Commas and newlines are handled here.
  void BeginArray();
  void EndArray();
  void BeginObject();
  void EndObject();
  void Key(std::string_view key);  // the next value belongs to it

  // Values.
  void String(std::string_view value);
  void Int(std::int64_t value);
  void Float(double value);
  void Bool(bool value);
  void Floats(std::span<const double> values);
  void Floats(std::initializer_list<double> values) { Floats(std::span(values.begin(), values.size())); }
  void Strings(std::span<const std::string> values);

  // Convenience: Key + value.
  void Field(std::string_view key, std::string_view value) { Key(key), String(value); }
  void Field(std::string_view key, const char* value) { Key(key), String(value); }
  void Field(std::string_view key, std::int64_t value) { Key(key), Int(value); }
  void Field(std::string_view key, int value) { Key(key), Int(value); }
  void FieldFloat(std::string_view key, double value) { Key(key), Float(value); }
  void FieldBool(std::string_view key, bool value) { Key(key), Bool(value); }

  // Flushes, closes and renames into place; returns the file size in bytes.
  std::uint64_t Finish();

  // One line, Python's default separators ({"a": 1, "b": [1, 2]}) instead of
  // indent=0. Set before the first value.
  bool compact = false;

 private:
  void BeforeValue();
  void Quoted(std::string_view text);
  void Flush();

  std::filesystem::path path_;
  std::filesystem::path temp_path_;
  std::FILE* file_ = nullptr;
  std::string buffer_;
  std::uint64_t bytes_ = 0;
  // Per nesting level: whether a value was already written (comma needed).
  std::string has_item_;  // one char per level, '0' or '1'
  bool after_key_ = false;
};

}  // namespace bev::synth
