#include "imageio/jpeg.h"

#include <cstdio>
// jpeglib.h needs FILE and size_t declared first.
#include <jerror.h>
#include <jpeglib.h>

#include <csetjmp>
#include <stdexcept>

#include "core/input_error.h"

namespace bev::imageio {
namespace {

struct ErrorManager {
  jpeg_error_mgr base;
  char message[JMSG_LENGTH_MAX];
};

[[noreturn]] void ThrowJpegError(j_common_ptr cinfo) {
  auto* manager = reinterpret_cast<ErrorManager*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, manager->message);
  throw std::runtime_error(manager->message);
}

void SilenceMessage(j_common_ptr) {}

}  // namespace

std::vector<std::uint8_t> EncodeJpegRgb(std::span<const std::uint8_t> rgb, int width, int height,
                                        int quality) {
  jpeg_compress_struct cinfo;
  ErrorManager error;
  cinfo.err = jpeg_std_error(&error.base);
  error.base.error_exit = ThrowJpegError;
  error.base.output_message = SilenceMessage;
  jpeg_create_compress(&cinfo);
  unsigned char* buffer = nullptr;
  unsigned long size = 0;
  try {
    jpeg_mem_dest(&cinfo, &buffer, &size);
    cinfo.image_width = static_cast<JDIMENSION>(width);
    cinfo.image_height = static_cast<JDIMENSION>(height);
    cinfo.input_components = 3;
    cinfo.in_color_space = JCS_RGB;
    jpeg_set_defaults(&cinfo);
    jpeg_set_quality(&cinfo, quality, TRUE);
    jpeg_start_compress(&cinfo, TRUE);
    while (cinfo.next_scanline < cinfo.image_height) {
      JSAMPROW row = const_cast<JSAMPROW>(rgb.data() +
                                          static_cast<std::size_t>(cinfo.next_scanline) * width * 3);
      jpeg_write_scanlines(&cinfo, &row, 1);
    }
    jpeg_finish_compress(&cinfo);
  } catch (...) {
    jpeg_destroy_compress(&cinfo);
    std::free(buffer);
    throw;
  }
  std::vector<std::uint8_t> out(buffer, buffer + size);
  jpeg_destroy_compress(&cinfo);
  std::free(buffer);
  return out;
}

namespace {

template <typename Body>
void WithDecompressor(std::span<const std::uint8_t> bytes, const std::string& source, Body body) {
  if (bytes.size() < 3 || bytes[0] != 0xFF || bytes[1] != 0xD8)
    throw InputError(source, "not a JPEG file (no SOI marker)");
  jpeg_decompress_struct cinfo;
  ErrorManager error;
  cinfo.err = jpeg_std_error(&error.base);
  error.base.error_exit = ThrowJpegError;
  error.base.output_message = SilenceMessage;
  jpeg_create_decompress(&cinfo);
  try {
    jpeg_mem_src(&cinfo, bytes.data(), static_cast<unsigned long>(bytes.size()));
    jpeg_read_header(&cinfo, TRUE);
    body(cinfo);
  } catch (const std::runtime_error& e) {
    jpeg_destroy_decompress(&cinfo);
    throw InputError(source, std::string("corrupt JPEG: ") + e.what());
  }
  jpeg_destroy_decompress(&cinfo);
}

}  // namespace

JpegInfo ReadJpegInfo(std::span<const std::uint8_t> bytes, const std::string& source) {
  JpegInfo info;
  WithDecompressor(bytes, source, [&](jpeg_decompress_struct& cinfo) {
    info = {static_cast<int>(cinfo.image_width), static_cast<int>(cinfo.image_height),
            cinfo.num_components};
  });
  return info;
}

std::vector<std::uint8_t> DecodeJpegRgb(std::span<const std::uint8_t> bytes,
                                        const std::string& source, JpegInfo* info) {
  std::vector<std::uint8_t> rgb;
  WithDecompressor(bytes, source, [&](jpeg_decompress_struct& cinfo) {
    cinfo.out_color_space = JCS_RGB;
    jpeg_start_decompress(&cinfo);
    const int width = static_cast<int>(cinfo.output_width);
    const int height = static_cast<int>(cinfo.output_height);
    rgb.resize(static_cast<std::size_t>(width) * height * 3);
    while (cinfo.output_scanline < cinfo.output_height) {
      JSAMPROW row = rgb.data() + static_cast<std::size_t>(cinfo.output_scanline) * width * 3;
      jpeg_read_scanlines(&cinfo, &row, 1);
    }
    jpeg_finish_decompress(&cinfo);
    if (info) *info = {width, height, 3};
  });
  return rgb;
}

}  // namespace bev::imageio
