#pragma once

#include <simdjson.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "dataset/nuscenes/token.h"

// Internal to the nuScenes reader: streaming access to a table file (one JSON
// array of objects) and typed field getters whose errors name file, record
// and field. Not part of the public API.
namespace bev::dataset::nuscenes::internal {

// Where a field is being read, for error messages.
struct RecordContext {
  const std::filesystem::path* file = nullptr;
  std::size_t record = 0;
};

// Calls `on_record(object, context)` for every element of the top-level JSON
// array in `file`, in file order. The file is read in chunks of about
// `chunk_bytes`, split at element boundaries, so memory stays bounded by the
// chunk (plus the largest record) however large the table is: no DOM of the
// whole file is ever built. 512 KiB keeps the window and the parser's own
// buffers in the L2 cache and faults in few pages: a trainval-scale load took
// 4.2 s against 4.7-5.2 s with 32 MiB chunks, and a one-scene run's tables a
// fifth less time. Throws InputError when the file is missing, is
// not an array of objects, is truncated, or holds invalid JSON. Exceptions
// thrown by `on_record` pass through unchanged.
void ForEachRecord(
    const std::filesystem::path& file,
    const std::function<void(simdjson::ondemand::object&, const RecordContext&)>& on_record,
    std::size_t chunk_bytes = std::size_t{512} << 10);

// Typed reads of one field value. `field` is only used in error messages.
std::string_view GetString(simdjson::ondemand::value& value, const RecordContext& where,
                           const char* field);
std::int64_t GetInt64(simdjson::ondemand::value& value, const RecordContext& where,
                      const char* field);
double GetDouble(simdjson::ondemand::value& value, const RecordContext& where,
                 const char* field);
bool GetBool(simdjson::ondemand::value& value, const RecordContext& where, const char* field);
// A 32-hex-char token. With `allow_empty`, "" gives a null Token (prev/next at
// the ends of a chain).
Token GetToken(simdjson::ondemand::value& value, const RecordContext& where, const char* field,
               bool allow_empty = false);
// An array of exactly `count` numbers into `out`.
void GetNumbers(simdjson::ondemand::value& value, const RecordContext& where, const char* field,
                std::size_t count, double* out);

// Asks the kernel to back [data, data + bytes) with transparent huge pages
// (Linux madvise; a no-op where unsupported). Call it on a large reserved,
// not yet touched buffer: multi-hundred-MB tables otherwise take one page
// fault per 4 KiB, which measured as a third of the load time.
void AdviseHugePages(const void* data, std::size_t bytes);

// Reserves `count` elements in `v` and advises huge pages for them.
template <typename T>
void ReserveHuge(std::vector<T>* v, std::size_t count) {
  v->reserve(count);
  AdviseHugePages(v->data(), v->capacity() * sizeof(T));
}

// Throws InputError naming the first of `names` whose bit (i for names[i]) is
// not set in `seen_mask`: a required field the record lacks.
void CheckRequired(std::uint64_t seen_mask, std::initializer_list<const char*> names,
                   const RecordContext& where);

}  // namespace bev::dataset::nuscenes::internal
