cmake_minimum_required(VERSION 3.25)
project(bevforge VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
add_compile_options(-Wall -Wextra)

option(BEV_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(BEV_BENCHMARKS "Build the Google Benchmark binaries" ON)
if(BEV_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# The sanitizer + libFuzzer build (fuzz/README.md): clang only. Everything gets
# ASan + UBSan (UB aborts, so the fuzzer sees it as a crash); the modules the
# fuzz targets feed (BEV_FUZZ_COVERAGE_MODULES, lib/CMakeLists.txt) also get
# libFuzzer's coverage instrumentation. fuzz/ links the targets with
# -fsanitize=fuzzer, and the tests and the CLI run under the same sanitizers
# (the coverage hooks are no-ops outside a fuzzer): `make test` compiles the
# tree twice, not three times. The compute modules (rasterising, visibility,
# the synthetic world) stay uninstrumented for coverage: no parser runs there,
# and its comparison hooks made the tests that build synthetic data crawl.
option(BEV_FUZZ "Sanitizer build with the libFuzzer targets in fuzz/ (clang)" OFF)
if(BEV_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "BEV_FUZZ=ON needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(GEOS REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(simdjson REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
# GDAL: the fused maps are Cloud-Optimized GeoTIFFs (COG driver, GDAL >= 3.1).
find_package(GDAL CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)
# zlib directly: libpng's compression settings (imageio/png.cc), and the tests and fuzz
# target that hold imageio/rle_deflate.cc to zlib's own bytes.
pkg_check_modules(ZLIB REQUIRED IMPORTED_TARGET zlib)
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
pkg_check_modules(JPEG REQUIRED IMPORTED_TARGET libjpeg)
pkg_check_modules(ARCHIVE REQUIRED IMPORTED_TARGET libarchive)
# libarchive is loaded with dlopen when shards are written or read
# (records/libarchive_api.h), not linked: its soname, from the library the
# development symlink names (libarchive.so -> libarchive.so.13.6.2).
find_library(ARCHIVE_LIB archive HINTS ${ARCHIVE_LIBRARY_DIRS} REQUIRED)
file(REAL_PATH ${ARCHIVE_LIB} ARCHIVE_LIB_FILE)
get_filename_component(ARCHIVE_LIB_NAME ${ARCHIVE_LIB_FILE} NAME)
if(NOT ARCHIVE_LIB_NAME MATCHES "^(libarchive\\.so\\.[0-9]+)")
  message(FATAL_ERROR "cannot tell libarchive's soname from ${ARCHIVE_LIB_FILE}")
endif()
set(BEV_LIBARCHIVE_SONAME ${CMAKE_MATCH_1})
add_library(bev_libarchive_headers INTERFACE)
target_include_directories(bev_libarchive_headers SYSTEM INTERFACE ${ARCHIVE_INCLUDE_DIRS})
target_compile_definitions(bev_libarchive_headers INTERFACE BEV_LIBARCHIVE_SONAME="${BEV_LIBARCHIVE_SONAME}")
target_link_libraries(bev_libarchive_headers INTERFACE ${CMAKE_DL_LIBS})
# Debian splits OpenCV into per-module -dev packages; only libopencv-dev ships the
# CMake config, and it drags in every module. We need core + imgproc only.
find_library(OPENCV_CORE_LIB opencv_core REQUIRED)
find_library(OPENCV_IMGPROC_LIB opencv_imgproc REQUIRED)
add_library(bev_opencv INTERFACE)
target_include_directories(bev_opencv SYSTEM INTERFACE /usr/include/opencv4)
target_link_libraries(bev_opencv INTERFACE ${OPENCV_IMGPROC_LIB} ${OPENCV_CORE_LIB})

enable_testing()
include(GoogleTest)

# Real dataset files live outside the repository; tests skip when they are absent.
set(BEV_FIXTURES_DIR "${CMAKE_SOURCE_DIR}/../shared/fixtures" CACHE PATH "Real-data fixtures")
set(BEV_VERSION "${PROJECT_VERSION}")

add_subdirectory(lib)
add_subdirectory(tools)
add_subdirectory(tests)
if(BEV_FUZZ)
  add_subdirectory(fuzz)
endif()
