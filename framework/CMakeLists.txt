add_library(liquefy_core SHARED
  src/options.cpp src/scenario.cpp src/registry.cpp src/world.cpp src/output.cpp
  src/simulation.cpp src/measure.cpp src/expression.cpp src/matrix.cpp src/matrix_run.cpp src/file_lock.cpp)

# Pore-fluid numerics shared by the fluid plugins and the tests (SUNDIALS CVODE, Eigen).
add_library(liquefy_fluid SHARED src/fluid_grid.cpp src/pressure.cpp src/grid_fluid.cpp
  src/profiles.cpp)
target_link_libraries(liquefy_fluid
  PUBLIC liquefy_core
  PRIVATE liquefy_warnings Eigen3::Eigen SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
          SUNDIALS::sunmatrixsparse_shared)
set_target_properties(liquefy_fluid PROPERTIES OUTPUT_NAME liquefy-fluid)
install(TARGETS liquefy_fluid LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
target_include_directories(liquefy_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(liquefy_core
  PUBLIC Boost::program_options Boost::filesystem spdlog::spdlog
  PRIVATE liquefy_warnings nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
target_compile_definitions(liquefy_core PRIVATE
  LIQUEFY_INSTALL_PLUGIN_DIR="${CMAKE_INSTALL_FULL_LIBDIR}/liquefy/plugins")
set_target_properties(liquefy_core PROPERTIES OUTPUT_NAME liquefy)

add_executable(liquefy app/main.cpp)
target_link_libraries(liquefy PRIVATE liquefy_core liquefy_warnings)
set_target_properties(liquefy PROPERTIES BUILD_RPATH "$ORIGIN/../lib" INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

install(TARGETS liquefy liquefy_core RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/liquefy DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
