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

# The project's plugins are built by the SDK's own liquefy_add_plugin (cmake/LiquefyPlugin.cmake),
# with the tree's warnings, tuning and RPATH added by a hook.
set(LIQUEFY_PLUGIN_CORE liquefy_core)
set(LIQUEFY_PLUGIN_INSTALL_DIR ${LIQUEFY_PLUGIN_SUBDIR})
function(liquefy_in_tree_plugin target)
  target_link_libraries(${target} PRIVATE liquefy_warnings liquefy_tuning)
  set_target_properties(${target} PROPERTIES BUILD_RPATH "$ORIGIN/../.." INSTALL_RPATH "$ORIGIN/../..")
  add_dependencies(liquefy ${target})
endfunction()
set(LIQUEFY_PLUGIN_HOOK liquefy_in_tree_plugin)
include(cmake/LiquefyPlugin.cmake)

add_subdirectory(plugins)

# The SDK: find_package(liquefy) in a user's plugin folder (examples/out-of-tree-plugin).
include(CMakePackageConfigHelpers)
set(LIQUEFY_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/liquefy)
file(STRINGS framework/include/liquefy/plugin.hpp abi_line REGEX "kAbiVersion = [0-9]+")
string(REGEX REPLACE ".*kAbiVersion = ([0-9]+).*" "\\1" LIQUEFY_ABI_VERSION "${abi_line}")
configure_package_config_file(cmake/liquefyConfig.cmake.in ${PROJECT_BINARY_DIR}/liquefyConfig.cmake
  INSTALL_DESTINATION ${LIQUEFY_CMAKE_DIR} PATH_VARS CMAKE_INSTALL_BINDIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/liquefyConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(EXPORT liquefyTargets NAMESPACE liquefy:: DESTINATION ${LIQUEFY_CMAKE_DIR})
install(FILES ${PROJECT_BINARY_DIR}/liquefyConfig.cmake ${PROJECT_BINARY_DIR}/liquefyConfigVersion.cmake
              cmake/LiquefyPlugin.cmake DESTINATION ${LIQUEFY_CMAKE_DIR})

if(LIQUEFY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
