#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>

namespace bev::records {

// Incremental MD5 (RFC 1321): the checksum the wids shard index records as
// `md5sum`. Not for security; only to detect a changed or truncated shard.
class Md5 {
 public:
  Md5();
  void Update(std::span<const std::uint8_t> bytes);
  // Lowercase hex of the 16-byte digest. Call once; the state is spent.
  std::string FinishHex();

 private:
  void Block(const std::uint8_t* block);
  std::array<std::uint32_t, 4> state_;
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffered_ = 0;
  std::uint64_t total_bytes_ = 0;
};

std::string Md5Hex(std::span<const std::uint8_t> bytes);

}  // namespace bev::records
