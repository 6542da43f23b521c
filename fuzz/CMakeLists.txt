# libFuzzer targets, one per parser, and the label deflater against zlib
# (fuzz/README.md). Built only with -DBEV_FUZZ=ON and clang; `make fuzz` /
# `make fuzz-short` configure and run them.
#
# bev_fuzzer(name LIBS...): executable fuzz_<name> from targets/<name>_fuzzer.cc.
set(BEV_FUZZERS)
function(bev_fuzzer name)
  add_executable(fuzz_${name} targets/${name}_fuzzer.cc)
  target_include_directories(fuzz_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(fuzz_${name} PRIVATE
                             BEV_FUZZ_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  target_link_libraries(fuzz_${name} PRIVATE ${ARGN})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer-no-link)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set(BEV_FUZZERS ${BEV_FUZZERS} fuzz_${name} PARENT_SCOPE)
endfunction()

# json_records.h (the table streamer) is internal to bev_dataset and uses simdjson.
bev_fuzzer(nuscenes_tables        bev_dataset)
bev_fuzzer(nuscenes_records       bev_dataset simdjson::simdjson)
bev_fuzzer(nuscenes_map_expansion bev_dataset)
bev_fuzzer(nuscenes_pcd_bin       bev_dataset)
bev_fuzzer(argoverse_calibration  bev_dataset)
bev_fuzzer(argoverse_pose         bev_dataset)
bev_fuzzer(argoverse_labels       bev_dataset)
bev_fuzzer(argoverse_ply          bev_dataset)
bev_fuzzer(argoverse_npy          bev_dataset)
bev_fuzzer(label_png              bev_records bev_imageio)
bev_fuzzer(label_npy              bev_records)
bev_fuzzer(tar_shard              bev_records)
bev_fuzzer(shard_manifest         bev_records)
bev_fuzzer(shard_index            bev_records)
bev_fuzzer(labels_json            bev_viewer bev_records)
# The chunk assembler deflates and checksums with zlib; libpng is its reference decoder.
find_package(ZLIB REQUIRED)
bev_fuzzer(label_png_chunks       bev_eval bev_imageio PkgConfig::PNG ZLIB::ZLIB)
# Differential: the label PNG deflater against zlib.
bev_fuzzer(rle_deflate            bev_imageio ZLIB::ZLIB)
bev_fuzzer(fuse_inputs            bev_fusemap bev_eval bev_records)

# Only what the fuzzers need: `cmake --build build-fuzz --target bev_fuzzers`.
add_custom_target(bev_fuzzers DEPENDS ${BEV_FUZZERS})
