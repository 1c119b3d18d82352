cmake_minimum_required(VERSION 3.25)
project(liquefy VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(LIQUEFY_NATIVE "Compile with -march=native (benchmarks only; default build runs on any x86-64)" OFF)
option(LIQUEFY_WERROR "Treat warnings as errors" OFF)
option(LIQUEFY_BUILD_TESTS "Build the Catch2 test suite" ON)
option(LIQUEFY_OPENMP "Thread the DEM with OpenMP" ON)

include(GNUInstallDirs)

# Everything lands in build/bin and build/lib so that the executable finds the plugins in
# <exe>/../lib/liquefy/plugins both in the build tree and in an install tree.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(LIQUEFY_PLUGIN_SUBDIR ${CMAKE_INSTALL_LIBDIR}/liquefy/plugins)
set(LIQUEFY_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR}/lib/liquefy/plugins)
set(CMAKE_BUILD_RPATH_USE_ORIGIN ON)

find_package(Boost 1.74 REQUIRED COMPONENTS filesystem program_options)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(spdlog 1.10 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)
if(LIQUEFY_OPENMP)
  find_package(OpenMP REQUIRED)
endif()

add_library(liquefy_warnings INTERFACE)
target_compile_options(liquefy_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(LIQUEFY_WERROR)
  target_compile_options(liquefy_warnings INTERFACE -Werror)
endif()
add_library(liquefy_tuning INTERFACE)
if(LIQUEFY_NATIVE)
  target_compile_options(liquefy_tuning INTERFACE -march=native)
endif()

add_subdirectory(framework)

# liquefy_add_plugin(NAME <name> SOURCES <files...> [LIBS <targets...>])
# One plugin = one folder = one shared library, loaded at run time only (never linked).
function(liquefy_add_plugin)
  cmake_parse_arguments(P "" "NAME" "SOURCES;LIBS" ${ARGN})
  set(target liquefy_plugin_${P_NAME})
  string(REPLACE "-" "_" target ${target})
  add_library(${target} MODULE ${P_SOURCES})
  target_link_libraries(${target} PRIVATE liquefy_core liquefy_warnings liquefy_tuning ${P_LIBS})
  set_target_properties(${target} PROPERTIES
    PREFIX "" OUTPUT_NAME "liquefy-${P_NAME}"
    LIBRARY_OUTPUT_DIRECTORY ${LIQUEFY_PLUGIN_OUTPUT_DIR}
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    BUILD_RPATH "$ORIGIN/../.." INSTALL_RPATH "$ORIGIN/../..")
  add_dependencies(liquefy ${target})
  install(TARGETS ${target} LIBRARY DESTINATION ${LIQUEFY_PLUGIN_SUBDIR})
endfunction()

add_subdirectory(plugins)

if(LIQUEFY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
