# liquefy_add_plugin(NAME <name> SOURCES <files...> [LIBS <targets...>])
#
# One plugin = one shared library (a MODULE: loaded at run time, never linked), named
# liquefy-<name>.so so that `liquefy` finds it on its plugin search path. The same function
# builds the project's own plugins and, through find_package(liquefy), a user's plugins in a
# folder of their own; the caller's scope says where:
#   LIQUEFY_PLUGIN_CORE         the core library target (liquefy_core in the tree, liquefy::core)
#   LIQUEFY_PLUGIN_OUTPUT_DIR   where the built libraries land (default: <build>/liquefy-plugins)
#   LIQUEFY_PLUGIN_INSTALL_DIR  where `cmake --install` puts them (default: lib/liquefy/plugins)
#   LIQUEFY_PLUGIN_HOOK         optional: a function called with each plugin target
function(liquefy_add_plugin)
  cmake_parse_arguments(P "" "NAME" "SOURCES;LIBS" ${ARGN})
  if(NOT P_NAME OR NOT P_SOURCES)
    message(FATAL_ERROR "liquefy_add_plugin: NAME and SOURCES are required")
  endif()
  if(NOT P_NAME MATCHES "^[a-z0-9][a-z0-9-]*$")
    message(FATAL_ERROR "liquefy_add_plugin: NAME '${P_NAME}': expected lower-case letters, "
                        "digits and dashes (it is the library's file name)")
  endif()
  if(P_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "liquefy_add_plugin(${P_NAME}): unknown arguments ${P_UNPARSED_ARGUMENTS}")
  endif()
  set(core ${LIQUEFY_PLUGIN_CORE})
  if(NOT core)
    set(core liquefy::core)
  endif()
  set(out ${LIQUEFY_PLUGIN_OUTPUT_DIR})
  if(NOT out)
    set(out ${CMAKE_BINARY_DIR}/liquefy-plugins)
  endif()
  set(dest ${LIQUEFY_PLUGIN_INSTALL_DIR})
  if(NOT dest)
    set(dest lib/liquefy/plugins)
  endif()
  string(REPLACE "-" "_" target "liquefy_plugin_${P_NAME}")
  add_library(${target} MODULE ${P_SOURCES})
  target_link_libraries(${target} PRIVATE ${core} ${P_LIBS})
  target_compile_features(${target} PRIVATE cxx_std_20)
  set_target_properties(${target} PROPERTIES
    PREFIX "" OUTPUT_NAME "liquefy-${P_NAME}" LIBRARY_OUTPUT_DIRECTORY ${out}
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  if(LIQUEFY_PLUGIN_HOOK)
    cmake_language(CALL ${LIQUEFY_PLUGIN_HOOK} ${target})
  endif()
  install(TARGETS ${target} LIBRARY DESTINATION ${dest})
endfunction()
