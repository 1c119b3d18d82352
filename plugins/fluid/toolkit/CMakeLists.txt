# The fluid toolkit: what the pore-fluid plugins and the diagnostics that read their fields share.
#   liquefy_fluid     the grid (grain <-> grid fields), GridFluid (the grid models' common part,
#                     check's derived figures), FluidFields, row profiles, the theory's closed forms
#   liquefy_pressure  the pore-pressure solvers (CVODE, Eigen): linked by dpp and drained only
add_library(liquefy_fluid SHARED src/fluid_grid.cpp src/grid_fluid.cpp src/profiles.cpp)
target_include_directories(liquefy_fluid PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(liquefy_fluid PUBLIC liquefy_core PRIVATE liquefy_warnings)
set_target_properties(liquefy_fluid PROPERTIES OUTPUT_NAME liquefy-fluid EXPORT_NAME fluid)

add_library(liquefy_pressure SHARED src/pressure.cpp)
target_link_libraries(liquefy_pressure
  PUBLIC liquefy_fluid
  PRIVATE liquefy_warnings Eigen3::Eigen SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
          SUNDIALS::sunmatrixsparse_shared)
set_target_properties(liquefy_pressure PROPERTIES OUTPUT_NAME liquefy-pressure EXPORT_NAME pressure)

install(TARGETS liquefy_fluid liquefy_pressure EXPORT liquefyTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/liquefy DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
