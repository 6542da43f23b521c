#include "records/libarchive_api.h"

#include <dlfcn.h>

#include <stdexcept>
#include <type_traits>
#include <string>

namespace bev::records {
namespace {

LibArchive Load() {
  // RTLD_LOCAL: its symbols (and those of what it links) stay its own. Never
  // closed: the shard writers may still hold its objects at exit.
  void* handle = ::dlopen(BEV_LIBARCHIVE_SONAME, RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr)
    throw std::runtime_error(std::string("cannot load libarchive (") + BEV_LIBARCHIVE_SONAME +
                             "), which tar shards need: " + ::dlerror() +
                             " (an installation problem: install Debian's libarchive13)");
  LibArchive api{};
  const auto bind = [handle](auto* function, const char* name) {
    void* symbol = ::dlsym(handle, name);
    if (symbol == nullptr)
      throw std::runtime_error(std::string(BEV_LIBARCHIVE_SONAME) + " has no " + name +
                               " (an installation problem: not the libarchive bevforge was built with)");
    *function = reinterpret_cast<std::remove_reference_t<decltype(*function)>>(symbol);
  };
  bind(&api.error_string, "archive_error_string");
  bind(&api.write_new, "archive_write_new");
  bind(&api.write_set_format_ustar, "archive_write_set_format_ustar");
  bind(&api.write_add_filter_none, "archive_write_add_filter_none");
  bind(&api.write_set_bytes_per_block, "archive_write_set_bytes_per_block");
  bind(&api.write_set_bytes_in_last_block, "archive_write_set_bytes_in_last_block");
  bind(&api.write_open, "archive_write_open");
  bind(&api.write_header, "archive_write_header");
  bind(&api.write_data, "archive_write_data");
  bind(&api.write_close, "archive_write_close");
  bind(&api.write_free, "archive_write_free");
  bind(&api.read_new, "archive_read_new");
  bind(&api.read_support_format_tar, "archive_read_support_format_tar");
  bind(&api.read_support_filter_none, "archive_read_support_filter_none");
  bind(&api.read_open_filename, "archive_read_open_filename");
  bind(&api.read_next_header, "archive_read_next_header");
  bind(&api.read_data, "archive_read_data");
  bind(&api.read_free, "archive_read_free");
  bind(&api.entry_new, "archive_entry_new");
  bind(&api.entry_free, "archive_entry_free");
  bind(&api.entry_clear, "archive_entry_clear");
  bind(&api.entry_set_pathname, "archive_entry_set_pathname");
  bind(&api.entry_set_filetype, "archive_entry_set_filetype");
  bind(&api.entry_set_perm, "archive_entry_set_perm");
  bind(&api.entry_set_size, "archive_entry_set_size");
  bind(&api.entry_set_mtime, "archive_entry_set_mtime");
  bind(&api.entry_set_uid, "archive_entry_set_uid");
  bind(&api.entry_set_gid, "archive_entry_set_gid");
  bind(&api.entry_pathname, "archive_entry_pathname");
  bind(&api.entry_size, "archive_entry_size");
  bind(&api.entry_filetype, "archive_entry_filetype");
  return api;
}

}  // namespace

const LibArchive& Libarchive() {
  // A throwing initialiser leaves it unset: the next call tries again.
  static const LibArchive api = Load();
  return api;
}

}  // namespace bev::records
