# The CLI: one thin file per subcommand, each registering itself in main.cc.
file(GLOB tool_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(bevforge ${tool_sources})
target_compile_definitions(bevforge PRIVATE BEV_VERSION="${BEV_VERSION}")
target_include_directories(bevforge PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(bevforge PRIVATE bev_pipeline bev_synth bev_dataset bev_records bev_labels
                      bev_viewer bev_splits bev_eval bev_fusemap CLI11::CLI11 nlohmann_json::nlohmann_json)
# GDAL's module beside the binary, the first place gdalio/gdal_io.h looks.
set_target_properties(bevforge_gdal PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# OpenCV's module beside the binary too (drawing/drawing.h).
set_target_properties(bevforge_opencv PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
