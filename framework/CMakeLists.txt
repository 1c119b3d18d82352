# The core: scenarios, options, the plugin registry, the scheduler, outputs, matrices. It knows
# roles and fields, not the paper's physics (that lives in plugins/ and the fluid toolkit).
add_library(liquefy_core SHARED
  src/options.cpp src/scenario.cpp src/registry.cpp src/world.cpp src/output.cpp
  src/simulation.cpp src/composition.cpp src/preflight.cpp src/schedule.cpp src/records.cpp src/stepper.cpp src/measure.cpp src/expression.cpp src/matrix.cpp src/matrix_run.cpp src/file_lock.cpp src/sha256.cpp src/law_checks.cpp src/checkpoint.cpp src/files.cpp)
add_custom_target(liquefy_commit_header
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/generated/liquefy_commit.hpp
          -P ${PROJECT_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/generated/liquefy_commit.hpp VERBATIM)
# The version and commit labels, in a library of their own: a commit that changes no code leaves
# the core's bytes, and with them every matrix cell's and checkpoint's build identity (the
# SHA-256 of the framework's libraries, core_libraries()), as they were.
add_library(liquefy_commit SHARED src/version.cpp)
add_dependencies(liquefy_commit liquefy_commit_header)
target_include_directories(liquefy_commit PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated
                                          PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(liquefy_commit PRIVATE liquefy_warnings)
target_compile_features(liquefy_commit PUBLIC cxx_std_20)
target_compile_definitions(liquefy_commit PRIVATE LIQUEFY_VERSION="${PROJECT_VERSION}")
set_target_properties(liquefy_commit PROPERTIES OUTPUT_NAME liquefy-commit EXPORT_NAME commit)
target_include_directories(liquefy_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                               $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(liquefy_core
  PUBLIC liquefy_commit Boost::program_options Boost::filesystem spdlog::spdlog
  PRIVATE liquefy_warnings nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
target_compile_features(liquefy_core PUBLIC cxx_std_20)
target_compile_definitions(liquefy_core PRIVATE
  LIQUEFY_INSTALL_PLUGIN_DIR="${CMAKE_INSTALL_FULL_LIBDIR}/liquefy/plugins")
# $ORIGIN: the core finds the commit library beside it, installed or not (a RUNPATH serves only
# its own object's dependencies)
set_target_properties(liquefy_core PROPERTIES OUTPUT_NAME liquefy EXPORT_NAME core BUILD_RPATH "$ORIGIN" INSTALL_RPATH "$ORIGIN")

add_executable(liquefy app/main.cpp)
target_link_libraries(liquefy PRIVATE liquefy_core liquefy_warnings)
set_target_properties(liquefy PROPERTIES BUILD_RPATH "$ORIGIN/../lib" INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

install(TARGETS liquefy liquefy_core liquefy_commit EXPORT liquefyTargets
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/liquefy DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
