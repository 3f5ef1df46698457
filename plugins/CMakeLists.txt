# Plugins: the SDK (headers + spindrift_add_plugin), the loader the hosts link, the
# example plugins and, with the tests, deliberately broken plugins.
include(GNUInstallDirs)
include(${CMAKE_CURRENT_SOURCE_DIR}/sdk/SpindriftPlugin.cmake)

# What a plugin compiles against: the engine headers (no engine library).
add_library(spindrift_plugin_sdk INTERFACE)
add_library(spindrift::plugin_sdk ALIAS spindrift_plugin_sdk)
target_include_directories(spindrift_plugin_sdk INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:include/spindrift>)
target_link_libraries(spindrift_plugin_sdk INTERFACE OpenMP::OpenMP_CXX)
set_target_properties(spindrift_plugin_sdk PROPERTIES EXPORT_NAME plugin_sdk)

# The loader (dlopen, ABI check, staging, search path), linked by every host. A host
# executable must export the engine's symbols for plugins: ENABLE_EXPORTS.
add_library(spindrift_plugin_host STATIC host/plugin_loader.cpp)
target_link_libraries(spindrift_plugin_host PUBLIC spindrift_strategies spindrift_core ${CMAKE_DL_LIBS})
target_compile_options(spindrift_plugin_host PRIVATE -Wall -Wextra)

add_subdirectory(examples)
if(SPINDRIFT_TESTS)
  add_subdirectory(testing)
endif()
