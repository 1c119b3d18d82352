find_package(Catch2 2.13 REQUIRED)
include(Catch)

# Libraries for the loader's error paths; kept out of the default search path.
set(LIQUEFY_TEST_PLUGIN_DIR ${PROJECT_BINARY_DIR}/tests/plugins)
foreach(name bad_abi no_manifest throwing crashing)
  add_library(test_plugin_${name} MODULE plugins/${name}.cpp)
  target_link_libraries(test_plugin_${name} PRIVATE liquefy_core)
  set_target_properties(test_plugin_${name} PROPERTIES PREFIX "" OUTPUT_NAME "test-${name}"
                        LIBRARY_OUTPUT_DIRECTORY ${LIQUEFY_TEST_PLUGIN_DIR})
endforeach()

add_executable(liquefy_tests
  main.cpp support.cpp
  test_contact_collision.cpp test_dem_integration.cpp test_plugins.cpp test_scenario.cpp
  test_hpp_driver_measure.cpp test_runs.cpp test_fluid.cpp test_diagnostics.cpp)
target_link_libraries(liquefy_tests PRIVATE liquefy_core liquefy_fluid liquefy_warnings Catch2::Catch2)
target_compile_definitions(liquefy_tests PRIVATE
  LIQUEFY_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  LIQUEFY_TEST_PLUGIN_DIR="${LIQUEFY_TEST_PLUGIN_DIR}"
  LIQUEFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  LIQUEFY_CLI="$<TARGET_FILE:liquefy>")
add_dependencies(liquefy_tests liquefy test_plugin_bad_abi test_plugin_no_manifest test_plugin_throwing
                 test_plugin_crashing)
set_target_properties(liquefy_tests PROPERTIES BUILD_RPATH "$ORIGIN/../lib")
catch_discover_tests(liquefy_tests WORKING_DIRECTORY ${PROJECT_BINARY_DIR})

# The reference page is generated from the plugins' declarations: it must not drift.
add_test(NAME docs_reference_is_current
  COMMAND sh -c "LIQUEFY_CLI=$<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}/tools/gen-reference ${PROJECT_BINARY_DIR}/reference.md >/dev/null && diff -u ${PROJECT_SOURCE_DIR}/docs/reference.md ${PROJECT_BINARY_DIR}/reference.md"
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})

# The plot tools on the small committed run folder (needs python3-numpy/matplotlib: setup-deps).
add_test(NAME plot_tools
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-plot-tools.sh $<TARGET_FILE:liquefy> ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR}/plot-tools-test)
set_tests_properties(plot_tools PROPERTIES SKIP_RETURN_CODE 77)
