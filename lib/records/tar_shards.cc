#include "records/tar_shards.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "core/check.h"
#include "core/files.h"
#include "core/input_error.h"
#include "records/json_integer.h"
#include "records/libarchive_api.h"
#include "records/md5.h"

namespace bev::records {
namespace {

constexpr std::uint64_t kBlock = 512;
constexpr std::size_t kUstarNameMax = 100;

std::uint64_t Padded(std::uint64_t size) { return (size + kBlock - 1) / kBlock * kBlock; }

// Where libarchive's output goes: a file descriptor, hashed on the way and
// buffered, since libarchive hands over one 512-byte block at a time.
struct Sink {
  int fd = -1;
  Md5 md5;
  std::uint64_t bytes = 0;
  std::string error;
  std::vector<std::uint8_t> buffer;

  bool Flush() {
    std::size_t done = 0;
    while (done < buffer.size()) {
      const ssize_t n = ::write(fd, buffer.data() + done, buffer.size() - done);
      if (n < 0) {
        error = std::string("write failed: ") + std::strerror(errno);
        return false;
      }
      done += static_cast<std::size_t>(n);
    }
    buffer.clear();
    return true;
  }
};

constexpr std::size_t kSinkBuffer = 1 << 20;

la_ssize_t SinkWrite(struct archive*, void* client, const void* buffer, size_t length) {
  Sink* sink = static_cast<Sink*>(client);
  const auto* data = static_cast<const std::uint8_t*>(buffer);
  sink->buffer.insert(sink->buffer.end(), data, data + length);
  if (sink->buffer.size() >= kSinkBuffer && !sink->Flush()) return -1;
  sink->md5.Update({data, length});
  sink->bytes += length;
  return static_cast<la_ssize_t>(length);
}

struct ArchiveWriteDeleter {
  void operator()(struct archive* a) const { Libarchive().write_free(a); }
};
struct ArchiveReadDeleter {
  void operator()(struct archive* a) const { Libarchive().read_free(a); }
};
struct EntryDeleter {
  void operator()(struct archive_entry* e) const { Libarchive().entry_free(e); }
};

void Check(struct archive* a, int status, const std::filesystem::path& path) {
  if (status < ARCHIVE_OK)
    throw std::runtime_error(path.string() + ": libarchive: " + Libarchive().error_string(a));
}

}  // namespace

std::uint64_t TarSampleBytes(std::span<const std::uint64_t> member_sizes) {
  std::uint64_t total = 0;
  for (std::uint64_t size : member_sizes) total += kBlock + Padded(size);
  return total;
}

bool ShardCutter::StartsShard(std::uint64_t sample_bytes) {
  const bool starts = in_shard_ == 0 || in_shard_ == limits_.max_samples ||
                      shard_bytes_ + sample_bytes > limits_.max_bytes;
  if (starts) {
    in_shard_ = 0;
    shard_bytes_ = kTarEndBytes;
  }
  ++in_shard_;
  shard_bytes_ += sample_bytes;
  return starts;
}

struct TarShardWriter::State {
  Sink sink;
  std::unique_ptr<struct archive, ArchiveWriteDeleter> archive;
  std::unique_ptr<struct archive_entry, EntryDeleter> entry;
};

TarShardWriter::TarShardWriter(std::filesystem::path path)
    : path_(std::move(path)),
      state_(std::make_unique<State>()) {
  std::filesystem::create_directories(path_.parent_path());
  Sink& sink = state_->sink;
  sink.buffer.reserve(kSinkBuffer + 2 * kBlock);
  // WriteFileAtomic's temp names (O_EXCL | O_NOFOLLOW, unpredictable), so a
  // planted symlink is never followed and PrepareOutputDir sweeps what a
  // killed run left behind.
  sink.fd = CreateTempFileFor(path_, &temp_);
  try {
    state_->archive.reset(Libarchive().write_new());
    struct archive* a = state_->archive.get();
    Check(a, Libarchive().write_set_format_ustar(a), path_);
    Check(a, Libarchive().write_add_filter_none(a), path_);
    // One 512-byte block per write and no padding of the last one: the file
    // size is then exactly TarSampleBytes + kTarEndBytes, so it can be
    // predicted from member sizes alone (ShardCutter's byte limit).
    Check(a, Libarchive().write_set_bytes_per_block(a, kBlock), path_);
    Check(a, Libarchive().write_set_bytes_in_last_block(a, 1), path_);
    Check(a, Libarchive().write_open(a, &sink, nullptr, SinkWrite, nullptr), path_);
    state_->entry.reset(Libarchive().entry_new());
  } catch (...) {
    Abandon();
    throw;
  }
}

TarShardWriter::~TarShardWriter() { Abandon(); }

void TarShardWriter::Abandon() {
  if (!state_) return;
  // archive_write_free also closes the archive; what that writes goes to the
  // sink of the temp file, which is removed next.
  state_->archive.reset();
  if (state_->sink.fd >= 0) ::close(state_->sink.fd);
  std::error_code ignored;
  std::filesystem::remove(temp_, ignored);
  state_.reset();
}

void TarShardWriter::Add(const ShardSample& sample) {
  BEV_CHECK(state_ != nullptr);
  if (sample.key.empty() || sample.key.find('.') != std::string::npos ||
      sample.key.find('/') != std::string::npos)
    throw std::invalid_argument("shard sample key '" + sample.key +
                                "' must be non-empty without '.' or '/'");
  struct archive* a = state_->archive.get();
  struct archive_entry* entry = state_->entry.get();
  for (const ShardMember& member : sample.members) {
    const std::string name = sample.key + "." + member.suffix;
    if (name.size() > kUstarNameMax)
      throw std::invalid_argument("tar member name over 100 bytes: " + name);
    Libarchive().entry_clear(entry);
    Libarchive().entry_set_pathname(entry, name.c_str());
    Libarchive().entry_set_filetype(entry, AE_IFREG);
    Libarchive().entry_set_perm(entry, 0644);
    Libarchive().entry_set_size(entry, static_cast<la_int64_t>(member.bytes.size()));
    Libarchive().entry_set_mtime(entry, 0, 0);
    Libarchive().entry_set_uid(entry, 0);
    Libarchive().entry_set_gid(entry, 0);
    Check(a, Libarchive().write_header(a, entry), path_);
    if (!member.bytes.empty() &&
        Libarchive().write_data(a, member.bytes.data(), member.bytes.size()) !=
            static_cast<la_ssize_t>(member.bytes.size()))
      throw std::runtime_error(path_.string() + ": libarchive: " + Libarchive().error_string(a));
  }
  ++samples_;
}

ShardEntry TarShardWriter::Close() {
  BEV_CHECK(state_ != nullptr);
  Sink& sink = state_->sink;
  Check(state_->archive.get(), Libarchive().write_close(state_->archive.get()), path_);
  if (!sink.error.empty() || !sink.Flush())
    throw std::runtime_error(temp_.string() + ": " + sink.error);
  if (::fsync(sink.fd) != 0) throw std::runtime_error(temp_.string() + ": fsync failed");
  ::close(sink.fd);
  sink.fd = -1;
  std::filesystem::rename(temp_, path_);
  ShardEntry result{path_.filename().string(), samples_, sink.bytes, sink.md5.FinishHex()};
  state_.reset();
  return result;
}

ShardEntry WriteTarShard(const std::filesystem::path& path, std::size_t count,
                         const std::function<ShardSample(std::size_t)>& sample_at) {
  TarShardWriter writer(path);
  for (std::size_t i = 0; i < count; ++i) writer.Add(sample_at(i));
  return writer.Close();
}

std::vector<TarMember> ReadTar(const std::filesystem::path& path) {
  RequireRegularFile(path);  // a FIFO would block the open
  // A member cannot hold more bytes than the archive: a forged size in a
  // header must not become an allocation.
  const std::uintmax_t archive_bytes = std::filesystem::file_size(path);
  std::unique_ptr<struct archive, ArchiveReadDeleter> a(Libarchive().read_new());
  Libarchive().read_support_format_tar(a.get());
  Libarchive().read_support_filter_none(a.get());
  if (Libarchive().read_open_filename(a.get(), path.c_str(), 1 << 16) != ARCHIVE_OK)
    throw InputError(path, std::string("not a readable tar: ") + Libarchive().error_string(a.get()));
  std::vector<TarMember> members;
  struct archive_entry* entry = nullptr;
  int status;
  while ((status = Libarchive().read_next_header(a.get(), &entry)) == ARCHIVE_OK) {
    if (Libarchive().entry_filetype(entry) != AE_IFREG) continue;
    TarMember member;
    const char* name = Libarchive().entry_pathname(entry);
    member.name = name != nullptr ? name : "";
    const la_int64_t declared = Libarchive().entry_size(entry);
    if (declared < 0 || static_cast<std::uintmax_t>(declared) > archive_bytes)
      throw InputError(path, member.name, "size",
                       "member declares " + std::to_string(declared) +
                           " bytes, more than the whole archive (" + std::to_string(archive_bytes) +
                           ")");
    member.bytes.resize(static_cast<std::size_t>(declared));
    // archive_read_data may return less than asked for: loop to the end.
    std::size_t filled = 0;
    while (filled < member.bytes.size()) {
      const la_ssize_t n =
          Libarchive().read_data(a.get(), member.bytes.data() + filled, member.bytes.size() - filled);
      if (n <= 0) throw InputError(path, member.name, "data", "truncated tar member");
      filled += static_cast<std::size_t>(n);
    }
    members.push_back(std::move(member));
  }
  if (status != ARCHIVE_EOF)
    throw InputError(path, std::string("corrupt tar: ") + Libarchive().error_string(a.get()));
  return members;
}

std::vector<ShardSample> GroupTarSamples(const std::filesystem::path& path,
                                         std::vector<TarMember> members) {
  std::vector<ShardSample> samples;
  for (TarMember& member : members) {
    const std::size_t dot = member.name.find('.');
    if (dot == std::string::npos || dot == 0)
      throw InputError(path, member.name, "name", "expected <key>.<suffix>");
    const std::string key = member.name.substr(0, dot);
    if (samples.empty() || samples.back().key != key) {
      for (const ShardSample& done : samples)
        if (done.key == key)
          throw InputError(path, member.name, "name", "key '" + key + "' split across the tar");
      samples.push_back({key, {}});
    }
    samples.back().members.push_back({member.name.substr(dot + 1), std::move(member.bytes)});
  }
  return samples;
}

std::string FileMd5(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open");
  Md5 md5;
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const auto n = static_cast<std::size_t>(in.gcount());
    md5.Update({reinterpret_cast<const std::uint8_t*>(buffer.data()), n});
  }
  return md5.FinishHex();
}

std::string ShardIndexJson(const std::string& name, std::span<const ShardEntry> shards) {
  nlohmann::ordered_json j;
  j["__kind__"] = "wids-shard-index-v1";
  j["wids_version"] = 1;
  j["name"] = name;
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const ShardEntry& s : shards)
    list.push_back(
        {{"url", s.url}, {"nsamples", s.nsamples}, {"filesize", s.filesize}, {"md5sum", s.md5sum}});
  j["shardlist"] = list;
  return j.dump(2) + "\n";
}

std::vector<ShardEntry> ReadShardIndex(const std::filesystem::path& path) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  // Not j.value("__kind__", ""): it throws type_error when the key holds a
  // non-string (a fuzz finding, fuzz/README.md).
  if (!j.is_object() || !j.contains("__kind__") || j.at("__kind__") != "wids-shard-index-v1")
    throw InputError(path, "record", "__kind__", "expected \"wids-shard-index-v1\"");
  const auto list = j.find("shardlist");
  if (list == j.end() || !list->is_array())
    throw InputError(path, "record", "shardlist", "missing or not a list");
  std::vector<ShardEntry> shards;
  for (std::size_t i = 0; i < list->size(); ++i) {
    const nlohmann::json& s = (*list)[i];
    ShardEntry entry;
    try {
      entry.url = s.at("url").get<std::string>();
      const auto nsamples = internal::JsonInteger<std::size_t>(s.at("nsamples"));
      const auto filesize = internal::JsonInteger<std::uint64_t>(s.at("filesize"));
      if (!nsamples || !filesize)
        throw InputError(path, "shardlist[" + std::to_string(i) + "]", "nsamples/filesize",
                         "expected a non-negative integer");
      entry.nsamples = *nsamples;
      entry.filesize = *filesize;
      entry.md5sum = s.at("md5sum").get<std::string>();
    } catch (const nlohmann::json::exception& e) {
      throw InputError(path, "shardlist[" + std::to_string(i) + "]", "url/nsamples/filesize/md5sum",
                       e.what());
    }
    if (!IsPlainFileName(entry.url))
      throw InputError(path, "shardlist[" + std::to_string(i) + "]", "url",
                       "'" + entry.url + "' is not a plain file name");
    shards.push_back(std::move(entry));
  }
  return shards;
}

}  // namespace bev::records
