// The nuScenes table streamer (dataset/nuscenes/json_records.h): a table is
// read in chunks split at record boundaries, so the scanner that finds those
// boundaries sees every byte. The first input byte picks the chunk size (1 ..
// 255 bytes, 0: the default 32 MiB, i.e. the whole file at once); the rest is
// the table. Differential check: a table read in small chunks must give exactly
// the records, in order, and the accept/reject verdict of the same table read
// at once.
#include <string>

#include "dataset/nuscenes/json_records.h"
#include "fuzz_support.h"

namespace {

namespace od = simdjson::ondemand;
namespace nu = bev::dataset::nuscenes::internal;

// Reads the fields the real table readers read, with the same getters, and
// logs what it saw.
std::string ReadTable(const std::filesystem::path& file, std::size_t chunk_bytes, bool* accepted) {
  std::string log;
  *accepted = bev::fuzz::ExpectOnlyInputErrors([&] {
    nu::ForEachRecord(
        file,
        [&](od::object& object, const nu::RecordContext& where) {
          log += "record " + std::to_string(where.record) + ":";
          for (od::field field : object) {
            const std::string_view key = field.unescaped_key();
            od::value value = field.value();
            log += std::string(key) + "=";
            if (key == "token") {
              log += nu::GetToken(value, where, "token").Hex();
            } else if (key == "prev" || key == "next") {
              log += nu::GetToken(value, where, "prev", /*allow_empty=*/true).Hex();
            } else if (key == "timestamp") {
              log += std::to_string(nu::GetInt64(value, where, "timestamp"));
            } else if (key == "rotation" || key == "translation") {
              double numbers[4];
              const std::size_t count = key == "rotation" ? 4 : 3;
              nu::GetNumbers(value, where, "numbers", count, numbers);
              for (std::size_t i = 0; i < count; ++i) log += std::to_string(numbers[i]) + ",";
            } else if (key == "x") {
              log += std::to_string(nu::GetDouble(value, where, "x"));
            } else if (key == "is_key_frame") {
              log += nu::GetBool(value, where, "is_key_frame") ? "true" : "false";
            } else if (key == "name" || key == "filename") {
              log += nu::GetString(value, where, "name");
            }
            log += ";";
          }
          log += "\n";
        },
        chunk_bytes);
  });
  return log;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return -1;
  const std::size_t chunk_bytes = data[0];
  const std::filesystem::path file = bev::fuzz::InputAsFile(data + 1, size - 1, "table.json");
  bool whole_ok = false;
  const std::string whole = ReadTable(file, std::size_t{32} << 20, &whole_ok);
  if (chunk_bytes == 0) return 0;
  bool chunked_ok = false;
  const std::string chunked = ReadTable(file, chunk_bytes, &chunked_ok);
  if (whole_ok != chunked_ok || (whole_ok && whole != chunked)) {
    std::fprintf(stderr,
                 "FINDING: chunk size %zu %s the table, the whole file is %s\n--- whole:\n%s"
                 "--- chunked:\n%s",
                 chunk_bytes, chunked_ok ? "accepts" : "rejects",
                 whole_ok ? "accepted" : "rejected", whole.c_str(), chunked.c_str());
    std::abort();
  }
  return 0;
}
