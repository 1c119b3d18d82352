# A user's own laws, built against an installed liquefy (never inside the project's tree):
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=/where/liquefy/is/installed
#   cmake --build build && ctest --test-dir build
#   liquefy run scenario.ini --plugin-path build/liquefy-plugins
cmake_minimum_required(VERSION 3.25)
project(my_liquefy_laws LANGUAGES CXX)

find_package(liquefy 0.1 REQUIRED)

# [sdk-add-plugin]
liquefy_add_plugin(NAME power-law-permeability SOURCES power_law_permeability.cpp)
liquefy_add_plugin(NAME hooke-restitution SOURCES hooke_restitution.cpp)
# [sdk-add-plugin]

# What a new law must test: the contract every law keeps (liquefy verify), and its own closed
# form (test_laws.cpp, through the SDK's registry like the CLI).
enable_testing()
set(plugins ${CMAKE_BINARY_DIR}/liquefy-plugins)
foreach(law power-law-permeability hooke-restitution)
  add_test(NAME verify-${law} COMMAND ${LIQUEFY_EXECUTABLE} verify ${law} --plugin-path ${plugins})
endforeach()
add_executable(test_laws test_laws.cpp)
target_link_libraries(test_laws PRIVATE liquefy::core)
add_test(NAME closed-forms COMMAND test_laws ${plugins})
add_test(NAME scenario COMMAND ${LIQUEFY_EXECUTABLE} run ${CMAKE_CURRENT_SOURCE_DIR}/scenario.ini
         --plugin-path ${plugins} --out ${CMAKE_BINARY_DIR}/run --force --quiet)
