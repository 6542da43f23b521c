# End-to-end, CLI, fixture and repository checks. They may use every module,
# and run the real `bevforge` binary.
file(GLOB e2e_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
if(e2e_sources)
  add_executable(bev_e2e_test ${e2e_sources})
  target_link_libraries(bev_e2e_test PRIVATE bev_pipeline bev_synth bev_dataset bev_records bev_geom
                        bev_labels bev_testing GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(bev_e2e_test PRIVATE
                             BEV_BINARY="$<TARGET_FILE:bevforge>"
                             BEV_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(bev_e2e_test bevforge)
  gtest_discover_tests(bev_e2e_test DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "BEV_FIXTURES_DIR=${BEV_FIXTURES_DIR}")
endif()

find_program(SYSTEM_PYTHON /usr/bin/python3)
file(GLOB py_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.py)
foreach(py IN LISTS py_tests)
  get_filename_component(py_name ${py} NAME_WE)
  add_test(NAME py_${py_name} COMMAND /usr/bin/python3 ${py}
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(py_${py_name} PROPERTIES
                       ENVIRONMENT "BEV_BINARY=$<TARGET_FILE:bevforge>;BEV_FIXTURES_DIR=${BEV_FIXTURES_DIR}"
                       SKIP_RETURN_CODE 77)
endforeach()
