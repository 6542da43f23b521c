#pragma once

#include <archive.h>
#include <archive_entry.h>

namespace bev::records {

// The libarchive functions the tar shards call, bound with dlopen on first
// use instead of at link time: libarchive brings a dozen libraries (ICU,
// libxml2, nettle, the compressors) whose loading and relocation took
// 2.5-4 ms of every bevforge start on this machine, while only runs that
// write or read shards use them. The declarations are libarchive's own
// (archive.h), so a changed signature fails to compile.
struct LibArchive {
  decltype(&::archive_error_string) error_string;
  decltype(&::archive_write_new) write_new;
  decltype(&::archive_write_set_format_ustar) write_set_format_ustar;
  decltype(&::archive_write_add_filter_none) write_add_filter_none;
  decltype(&::archive_write_set_bytes_per_block) write_set_bytes_per_block;
  decltype(&::archive_write_set_bytes_in_last_block) write_set_bytes_in_last_block;
  decltype(&::archive_write_open) write_open;
  decltype(&::archive_write_header) write_header;
  decltype(&::archive_write_data) write_data;
  decltype(&::archive_write_close) write_close;
  decltype(&::archive_write_free) write_free;
  decltype(&::archive_read_new) read_new;
  decltype(&::archive_read_support_format_tar) read_support_format_tar;
  decltype(&::archive_read_support_filter_none) read_support_filter_none;
  decltype(&::archive_read_open_filename) read_open_filename;
  decltype(&::archive_read_next_header) read_next_header;
  decltype(&::archive_read_data) read_data;
  decltype(&::archive_read_free) read_free;
  decltype(&::archive_entry_new) entry_new;
  decltype(&::archive_entry_free) entry_free;
  decltype(&::archive_entry_clear) entry_clear;
  decltype(&::archive_entry_set_pathname) entry_set_pathname;
  decltype(&::archive_entry_set_filetype) entry_set_filetype;
  decltype(&::archive_entry_set_perm) entry_set_perm;
  decltype(&::archive_entry_set_size) entry_set_size;
  decltype(&::archive_entry_set_mtime) entry_set_mtime;
  decltype(&::archive_entry_set_uid) entry_set_uid;
  decltype(&::archive_entry_set_gid) entry_set_gid;
  decltype(&::archive_entry_pathname) entry_pathname;
  decltype(&::archive_entry_size) entry_size;
  decltype(&::archive_entry_filetype) entry_filetype;
};

// libarchive (BEV_LIBARCHIVE_SONAME, the soname the build found), loaded
// once, thread-safely. Throws std::runtime_error naming the library and what
// is missing when it cannot be loaded (an installation problem); the next
// call tries again.
const LibArchive& Libarchive();

}  // namespace bev::records
