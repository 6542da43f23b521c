# One target per module. The DEPS lists below are the architecture diagram:
# a module may include headers only from itself and from what it depends on
# (tests/include_rules_test.py checks this against the same table).
#
# bev_module(name [DEPS public...] [PRIVATE_DEPS private...]
#            [LOADABLE target LOADABLE_DEPS libs...])
#   library bev_<name> from <name>/**/*.cc minus *_test.cc / *_benchmark.cc,
#   test binary bev_<name>_test from <name>/**/*_test.cc (registered with CTest),
#   benchmark binary bev_<name>_benchmark from <name>/**/*_benchmark.cc.
#   LOADABLE: <name>/module/*.cc form a shared object `lib<target>.so` (a CMake
#   MODULE, dlopened at run time, linked with LOADABLE_DEPS only); building
#   bev_<name> builds it.
function(bev_module name)
  cmake_parse_arguments(ARG "" "LOADABLE" "DEPS;PRIVATE_DEPS;LOADABLE_DEPS" ${ARGN})
  file(GLOB_RECURSE all_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cc)
  set(lib_sources)
  set(test_sources)
  set(bench_sources)
  set(loadable_sources)
  foreach(src IN LISTS all_sources)
    if(ARG_LOADABLE AND src MATCHES "/${name}/module/")
      list(APPEND loadable_sources ${src})
    elseif(src MATCHES "_test\\.cc$")
      list(APPEND test_sources ${src})
    elseif(src MATCHES "_benchmark\\.cc$")
      list(APPEND bench_sources ${src})
    else()
      list(APPEND lib_sources ${src})
    endif()
  endforeach()
  if(lib_sources)
    add_library(bev_${name} STATIC ${lib_sources})
    target_include_directories(bev_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(bev_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
    if(BEV_FUZZ AND name IN_LIST BEV_FUZZ_COVERAGE_MODULES)
      target_compile_options(bev_${name} PRIVATE -fsanitize=fuzzer-no-link)
    endif()
  else()
    add_library(bev_${name} INTERFACE)
    target_include_directories(bev_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(bev_${name} INTERFACE ${ARG_DEPS})
  endif()
  if(ARG_LOADABLE)
    add_library(${ARG_LOADABLE} MODULE ${loadable_sources})
    target_include_directories(${ARG_LOADABLE} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${ARG_LOADABLE} PRIVATE ${ARG_LOADABLE_DEPS})
    add_dependencies(bev_${name} ${ARG_LOADABLE})
  endif()
  if(test_sources)
    add_executable(bev_${name}_test ${test_sources})
    target_link_libraries(bev_${name}_test PRIVATE bev_${name} ${ARG_PRIVATE_DEPS} bev_testing GTest::gtest_main)
    gtest_discover_tests(bev_${name}_test DISCOVERY_TIMEOUT 60
                         PROPERTIES ENVIRONMENT "BEV_FIXTURES_DIR=${BEV_FIXTURES_DIR}")
  endif()
  if(bench_sources AND BEV_BENCHMARKS)
    add_executable(bev_${name}_benchmark ${bench_sources})
    target_link_libraries(bev_${name}_benchmark PRIVATE bev_${name} ${ARG_PRIVATE_DEPS} bev_testing benchmark::benchmark)
  endif()
endfunction()

# The modules whose code the fuzz targets (fuzz/) reach: the readers of
# untrusted bytes and what they call. With BEV_FUZZ they carry libFuzzer's
# coverage instrumentation; the others only the sanitizers.
set(BEV_FUZZ_COVERAGE_MODULES core geom imageio scene dataset records viewer eval fuse fusemap)

# Test-only helpers (fixture lookup, temp dirs). Not linked into the product.
add_library(bev_testing STATIC testing/testing.cc)
target_include_directories(bev_testing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bev_testing PUBLIC GTest::gtest)

bev_module(core       PRIVATE_DEPS ${CMAKE_DL_LIBS})
bev_module(geom       DEPS bev_core Eigen3::Eigen PRIVATE_DEPS GEOS::geos_c)
# The devkit's patch arithmetic is reproduced product by product: no fused
# multiply-adds (numpy and CPython round each operation).
set_source_files_properties(geom/devkit_patch.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
bev_module(imageio    DEPS bev_core PRIVATE_DEPS PkgConfig::PNG PkgConfig::ZLIB PkgConfig::JPEG PkgConfig::DEFLATE)
bev_module(scene      DEPS bev_core bev_geom)
# OpenCV behind dlopen (drawing/drawing.h): only the module libbevforge_opencv.so
# links it, so a run that draws no figure and no reference fill never loads it.
bev_module(drawing    PRIVATE_DEPS bev_core LOADABLE bevforge_opencv LOADABLE_DEPS bev_opencv)
target_compile_definitions(bev_drawing PRIVATE BEV_OPENCV_MODULE_BUILD_PATH="$<TARGET_FILE:bevforge_opencv>")
bev_module(raster     DEPS bev_core bev_geom PRIVATE_DEPS bev_drawing)
target_link_libraries(bev_raster_test PRIVATE bev_opencv)  # devkit_draw_test's oracle calls OpenCV itself
bev_module(visibility DEPS bev_core bev_geom)
# The trace's per-return loops vectorise only with sqrt free of its errno
# test (never read) and without trap semantics (no FP trap is ever enabled):
# the same IEEE operations, the same results.
set_source_files_properties(visibility/lidar_trace.cc PROPERTIES COMPILE_OPTIONS
                            "-fno-math-errno;-fno-trapping-math")
bev_module(dataset    DEPS bev_scene bev_imageio PRIVATE_DEPS simdjson::simdjson nlohmann_json::nlohmann_json GEOS::geos_c Threads::Threads)
bev_module(synth      DEPS bev_core bev_geom bev_imageio PRIVATE_DEPS nlohmann_json::nlohmann_json GEOS::geos_c)
bev_module(labels     DEPS bev_scene bev_raster bev_visibility)
bev_module(records    DEPS bev_core bev_geom bev_imageio PRIVATE_DEPS bev_libarchive_headers nlohmann_json::nlohmann_json)
bev_module(viewer     DEPS bev_core bev_geom bev_imageio bev_records PRIVATE_DEPS bev_drawing nlohmann_json::nlohmann_json)
bev_module(eval       DEPS bev_core bev_imageio bev_records PRIVATE_DEPS bev_drawing nlohmann_json::nlohmann_json Threads::Threads)
bev_module(fuse       DEPS bev_core bev_geom)
bev_module(splits     DEPS bev_core bev_geom PRIVATE_DEPS GEOS::geos_c nlohmann_json::nlohmann_json)
# GDAL behind dlopen (gdalio/gdal_io.h): only the module libbevforge_gdal.so
# links it, so a run that makes or reads no fused map never loads it.
bev_module(gdalio     PRIVATE_DEPS bev_core LOADABLE bevforge_gdal LOADABLE_DEPS GDAL::GDAL)
target_compile_definitions(bev_gdalio PRIVATE BEV_GDAL_MODULE_BUILD_PATH="$<TARGET_FILE:bevforge_gdal>")
bev_module(fusemap    DEPS bev_fuse bev_records bev_eval bev_viewer PRIVATE_DEPS bev_gdalio nlohmann_json::nlohmann_json)
bev_module(pipeline   DEPS bev_dataset bev_labels bev_records Threads::Threads PRIVATE_DEPS nlohmann_json::nlohmann_json)
target_compile_definitions(bev_pipeline PRIVATE BEV_SPLITS_DIR="${CMAKE_SOURCE_DIR}/splits"
                           BEV_LAYERSETS_DIR="${CMAKE_SOURCE_DIR}/layersets"
                           BEV_VERSION="${BEV_VERSION}")
