#include "dataset/nuscenes/json_records.h"

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstring>
#include <memory>

#include <sys/mman.h>
#include <unistd.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/files.h"
#include "core/input_error.h"

namespace bev::dataset::nuscenes::internal {
namespace {

std::string Describe(simdjson::error_code code) { return simdjson::error_message(code); }

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

// Finds the ends of top-level array elements in a byte stream. The state
// survives between chunks, so a record split across two reads is fine.
// Strings are tracked (with escapes) so braces inside text do not count.
class ElementScanner {
 public:
  explicit ElementScanner(const std::filesystem::path& file) : file_(file) {}

  // Scans buf[from, size). Returns the offset just past the last element that
  // is complete within buf (or `none` when none completed), and sets
  // *array_closed when the closing ']' was seen.
  std::size_t Scan(const char* buf, std::size_t from, std::size_t size, std::size_t record_base,
                   std::size_t* elements_seen, bool* array_closed) {
    std::size_t last_end = kNoEnd;
    for (std::size_t i = from; i < size; ++i) {
      if (in_string_) {
        // memchr to the next quote (most bytes are inside strings). A quote
        // preceded by an odd run of backslashes is escaped. The run never
        // reaches past the string's opening quote, which is still in buf.
        const void* quote = std::memchr(buf + i, '"', size - i);
        if (quote == nullptr) break;
        i = static_cast<std::size_t>(static_cast<const char*>(quote) - buf);
        std::size_t backslashes = 0;
        while (buf[i - 1 - backslashes] == '\\') ++backslashes;
        if (backslashes % 2 == 0) in_string_ = false;
        continue;
      }
      const char c = buf[i];
      if (closed_) {
        if (!IsSpace(c))
          throw InputError(file_, "unexpected content after the closing ']' of the table");
        continue;
      }
      if (depth_ == 0) {
        if (c == '[') {
          depth_ = 1;
        } else if (!IsSpace(c)) {
          throw InputError(file_, "not a JSON array of records");
        }
        continue;
      }
      if (depth_ == 1) {
        // Exactly one ',' between records, none before the first or after the
        // last: a chunked read parses records a few at a time, so the
        // separators are checked here or never (found by the chunked-vs-whole
        // check of fuzz_nuscenes_records, fuzz/README.md).
        if (IsSpace(c)) continue;
        const std::size_t record = record_base + *elements_seen;
        if (c == ',') {
          if (!after_element_) throw InputError(file_, record, "", "unexpected ',' between records");
          after_element_ = false;
          after_comma_ = true;
          continue;
        }
        if (c == ']') {
          if (after_comma_) throw InputError(file_, record, "", "',' before the closing ']'");
          closed_ = true;
          *array_closed = true;
          continue;
        }
        if (c != '{') throw InputError(file_, record, "", "record is not a JSON object");
        if (after_element_) throw InputError(file_, record, "", "missing ',' between records");
        after_comma_ = false;
        depth_ = 2;
        continue;
      }
      // Inside a record only quotes and brackets count: skip to the next
      // (the loop's ++i lands on it).
      if (!kInRecordSyntax[static_cast<unsigned char>(c)]) {
        i = NextInRecordSyntax(buf, i + 1, size) - 1;
        continue;
      }
      switch (c) {
        case '"':
          in_string_ = true;
          break;
        case '{':
        case '[':
          ++depth_;
          break;
        case '}':
        case ']':
          if (--depth_ == 1) {
            last_end = i + 1;
            ++*elements_seen;
            after_element_ = true;
          }
          break;
        default:
          break;
      }
    }
    return last_end;
  }

  bool inside_element() const { return depth_ >= 2; }
  bool opened() const { return depth_ >= 1 || closed_; }
  static constexpr std::size_t kNoEnd = static_cast<std::size_t>(-1);

 private:
  static bool IsSpace(char c) { return c == ' ' || c == '\n' || c == '\r' || c == '\t'; }
  // The bytes the scan acts on inside a record.
  static constexpr std::array<bool, 256> kInRecordSyntax = [] {
    std::array<bool, 256> table{};
    for (const char c : {'"', '{', '}', '[', ']'}) table[static_cast<unsigned char>(c)] = true;
    return table;
  }();
  // The first of buf[i, size) in kInRecordSyntax, or size. Sixteen bytes a
  // step with SSE2 (every x86-64 has it): byte by byte, this skip over
  // numbers and white space was a fifth of a table's load.
  static std::size_t NextInRecordSyntax(const char* buf, std::size_t i, std::size_t size) {
#if defined(__SSE2__)
    // c | 0x20 turns '[' ']' into '{' '}' and no other byte into either.
    for (; i + 16 <= size; i += 16) {
      const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(buf + i));
      const __m128i folded = _mm_or_si128(c, _mm_set1_epi8(0x20));
      const __m128i hit = _mm_or_si128(
          _mm_or_si128(_mm_cmpeq_epi8(folded, _mm_set1_epi8('{')), _mm_cmpeq_epi8(folded, _mm_set1_epi8('}'))),
          _mm_cmpeq_epi8(c, _mm_set1_epi8('"')));
      if (const int mask = _mm_movemask_epi8(hit); mask != 0) return i + static_cast<std::size_t>(__builtin_ctz(mask));
    }
#endif
    while (i < size && !kInRecordSyntax[static_cast<unsigned char>(buf[i])]) ++i;
    return i;
  }

  const std::filesystem::path& file_;
  int depth_ = 0;
  bool in_string_ = false;
  bool closed_ = false;
  bool after_element_ = false;  // at depth 1: a record just closed
  bool after_comma_ = false;    // at depth 1: a ',' since the last record
};

}  // namespace

void ForEachRecord(
    const std::filesystem::path& file,
    const std::function<void(simdjson::ondemand::object&, const RecordContext&)>& on_record,
    std::size_t chunk_bytes) {
  if (!std::filesystem::exists(file)) throw InputError(file, "cannot open table file");
  RequireRegularFile(file);  // a FIFO would block fopen, a directory fails late
  std::unique_ptr<std::FILE, FileCloser> stream(std::fopen(file.c_str(), "rb"));
  if (!stream) throw InputError(file, "cannot open table file");

  // Small tables need no 32 MiB buffer.
  std::error_code size_error;
  const std::uintmax_t file_size = std::filesystem::file_size(file, size_error);
  if (!size_error && file_size + 1 < chunk_bytes) chunk_bytes = static_cast<std::size_t>(file_size + 1);
  ElementScanner scanner(file);
  simdjson::ondemand::parser parser;
  // Size the parser once for a chunk plus a carried-over record, so it does
  // not reallocate (and fault in new pages) whenever a window is a few bytes
  // longer than the last. A larger window still grows it on demand.
  if (parser.allocate(chunk_bytes + chunk_bytes / 4 + 4096))
    throw InputError(file, "out of memory for the JSON parser");
  // buf holds unparsed bytes: [0, pending) carries over from the previous
  // read; elements start at `first_element` (the '{' or a separating ',').
  std::vector<char> buf;
  std::vector<char> chunk;  // fallback copy: "[" + complete elements + "]" + padding
  std::size_t filled = 0;
  std::size_t scanned = 0;
  std::size_t record_base = 0;  // index of the first record in buf
  std::size_t elements_in_buf = 0;
  bool closed = false;
  bool eof = false;
  RecordContext where{&file, 0};

  while (!eof) {
    // Room for the read, the window's closing ']' and simdjson's padding.
    const std::size_t needed = filled + chunk_bytes + 1 + simdjson::SIMDJSON_PADDING;
    if (buf.size() < needed) {
      // Grow by doubling: each reallocation copies and faults in fresh pages.
      if (buf.capacity() < needed) ReserveHuge(&buf, std::max(needed, 2 * buf.capacity()));
      buf.resize(needed);
    }
    const std::size_t got = std::fread(buf.data() + filled, 1, chunk_bytes, stream.get());
    if (got < chunk_bytes) {
      if (std::ferror(stream.get())) throw InputError(file, "read error");
      eof = true;
    }
    filled += got;
    const std::size_t end =
        scanner.Scan(buf.data(), scanned, filled, record_base, &elements_in_buf, &closed);
    scanned = filled;
    if (end == ElementScanner::kNoEnd) continue;

    // Everything before `end` is a whole number of elements (with separators
    // and leading whitespace / '['), so wrapping it in [ ] makes a valid array.
    std::size_t begin = 0;
    if (record_base == 0) {
      while (begin < end && buf[begin] != '[') ++begin;
      ++begin;  // past the table's own '['
    }
    while (begin < end && buf[begin] != '{') ++begin;  // skip ", " between chunks
    // Parse [begin, end) as "[" + elements + "]". In place when the byte
    // before `begin` is free to overwrite (the ',' or '[' before a record; it
    // is restored after), else through a copy.
    const std::size_t length = end - begin;
    const char* window = nullptr;
    std::size_t window_capacity = 0;
    char saved_before = 0;
    const char saved_after = buf[end];
    const bool in_place = begin > 0;
    if (in_place) {
      saved_before = buf[begin - 1];
      buf[begin - 1] = '[';
      buf[end] = ']';
      window = buf.data() + begin - 1;
      window_capacity = buf.size() - (begin - 1);
    } else {
      if (chunk.size() < length + 2 + simdjson::SIMDJSON_PADDING)
        chunk.resize(length + 2 + simdjson::SIMDJSON_PADDING);
      chunk[0] = '[';
      std::copy(buf.begin() + static_cast<std::ptrdiff_t>(begin),
                buf.begin() + static_cast<std::ptrdiff_t>(end), chunk.begin() + 1);
      chunk[length + 1] = ']';
      window = chunk.data();
      window_capacity = chunk.size();
    }
    where.record = record_base;
    try {
      simdjson::ondemand::document doc = parser.iterate(window, length + 2, window_capacity);
      simdjson::ondemand::array records = doc.get_array();
      for (simdjson::ondemand::value value : records) {
        simdjson::ondemand::object object = value.get_object();
        on_record(object, where);
        ++where.record;
      }
    } catch (const simdjson::simdjson_error& e) {
      throw InputError(file, where.record, "", std::string("invalid JSON: ") + e.what());
    }
    if (in_place) {
      buf[begin - 1] = saved_before;
      buf[end] = saved_after;
    }
    record_base += elements_in_buf;
    elements_in_buf = 0;
    // Keep the incomplete tail for the next read.
    std::copy(buf.begin() + static_cast<std::ptrdiff_t>(end),
              buf.begin() + static_cast<std::ptrdiff_t>(filled), buf.begin());
    filled -= end;
    scanned -= end;
  }
  if (!closed) {
    throw InputError(file, scanner.opened() ? "truncated: the table's JSON array is not closed"
                                            : "empty file: expected a JSON array of records");
  }
}

void AdviseHugePages(const void* data, std::size_t bytes) {
  constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
  if (bytes < 2 * kHugePage) return;
  // madvise wants page-aligned bounds; advise the whole huge pages inside.
  const auto begin = (reinterpret_cast<std::uintptr_t>(data) + kHugePage - 1) & ~(kHugePage - 1);
  const auto end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kHugePage - 1);
  if (end > begin)
    ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // advisory only
}

std::string_view GetString(simdjson::ondemand::value& value, const RecordContext& where,
                           const char* field) {
  std::string_view text;
  if (const auto error = value.get_string().get(text); error)
    throw InputError(*where.file, where.record, field, "expected a string (" + Describe(error) + ")");
  return text;
}

std::int64_t GetInt64(simdjson::ondemand::value& value, const RecordContext& where,
                      const char* field) {
  std::int64_t number = 0;
  if (const auto error = value.get_int64().get(number); error)
    throw InputError(*where.file, where.record, field, "expected an integer (" + Describe(error) + ")");
  return number;
}

double GetDouble(simdjson::ondemand::value& value, const RecordContext& where, const char* field) {
  double number = 0;
  if (const auto error = value.get_double().get(number); error)
    throw InputError(*where.file, where.record, field, "expected a number (" + Describe(error) + ")");
  return number;
}

bool GetBool(simdjson::ondemand::value& value, const RecordContext& where, const char* field) {
  bool flag = false;
  if (const auto error = value.get_bool().get(flag); error)
    throw InputError(*where.file, where.record, field, "expected true/false (" + Describe(error) + ")");
  return flag;
}

Token GetToken(simdjson::ondemand::value& value, const RecordContext& where, const char* field,
               bool allow_empty) {
  // Nearly every token is 32 hex digits with no escape: read from the
  // document itself, without consuming the value (the record's iteration
  // skips it), where get_string would first copy it into the parser's string
  // buffer (BM_LoadTables/0 4 % slower). Anything else takes get_string's
  // way, errors included.
  const std::string_view raw = value.raw_json_token();
  if (raw.size() >= 34 && raw[0] == '"' && raw[33] == '"')
    if (const std::optional<Token> token = Token::FromHex(raw.substr(1, 32))) return *token;
  const std::string_view text = GetString(value, where, field);
  if (allow_empty && text.empty()) return Token{};
  const std::optional<Token> token = Token::FromHex(text);
  if (!token)
    throw InputError(*where.file, where.record, field,
                     "expected a token of 32 lowercase hex characters, got \"" + std::string(text) +
                         "\"");
  return *token;
}

void GetNumbers(simdjson::ondemand::value& value, const RecordContext& where, const char* field,
                std::size_t count, double* out) {
  simdjson::ondemand::array array;
  if (value.get_array().get(array))
    throw InputError(*where.file, where.record, field,
                     "expected an array of " + std::to_string(count) + " numbers");
  std::size_t n = 0;
  for (auto element : array) {
    double number = 0;
    if (n >= count || element.get_double().get(number))
      throw InputError(*where.file, where.record, field,
                       "expected an array of " + std::to_string(count) + " numbers");
    out[n++] = number;
  }
  if (n != count)
    throw InputError(*where.file, where.record, field,
                     "expected an array of " + std::to_string(count) + " numbers, got " +
                         std::to_string(n));
}

void CheckRequired(std::uint64_t seen_mask, std::initializer_list<const char*> names,
                   const RecordContext& where) {
  int bit = 0;
  for (const char* name : names) {
    if ((seen_mask & (std::uint64_t{1} << bit)) == 0)
      throw InputError(*where.file, where.record, name, "missing");
    ++bit;
  }
}

}  // namespace bev::dataset::nuscenes::internal
