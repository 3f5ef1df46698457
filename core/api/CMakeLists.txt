# libspindrift (target spindrift_lib; the name spindrift is the program): the engine as one shared library for embedding (C API spindrift.h, the
# C++ wrapper spindrift.hpp) and as the host that plugins resolve the engine from. Built
# from the object files of the core, the built-in strategies and the plugin loader, so
# that every engine symbol a plugin may need is in it (and exported).
include(GNUInstallDirs)
add_library(spindrift_lib SHARED
  spindrift_api.cpp
  $<TARGET_OBJECTS:spindrift_core>
  $<TARGET_OBJECTS:spindrift_strategies>
  $<TARGET_OBJECTS:spindrift_plugin_host>)
add_library(spindrift::spindrift ALIAS spindrift_lib)
target_include_directories(spindrift_lib
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(spindrift_lib PRIVATE OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus fmt::fmt ${HDF5_C_LIBRARIES}
  ${CMAKE_DL_LIBS})
if(SPINDRIFT_HAVE_CUDA)
  target_link_libraries(spindrift_lib PRIVATE CUDA::cudart)
  target_compile_definitions(spindrift_lib PRIVATE SPINDRIFT_HAVE_CUDA=1)
endif()
target_compile_definitions(spindrift_lib PRIVATE SPINDRIFT_VERSION="${PROJECT_VERSION}")
target_compile_options(spindrift_lib PRIVATE -Wall -Wextra)
set_target_properties(spindrift_lib PROPERTIES OUTPUT_NAME spindrift EXPORT_NAME spindrift VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  INSTALL_RPATH "$ORIGIN" INSTALL_RPATH_USE_LINK_PATH ON)  # e.g. the CUDA runtime

# The C example game loop (apps/embed_example.c).
add_executable(embed_example ${PROJECT_SOURCE_DIR}/apps/embed_example.c)
target_link_libraries(embed_example PRIVATE spindrift_lib m)

# --- install: headers, libraries, plugins, CMake package ---------------------------
install(TARGETS spindrift_lib spindrift_plugin_sdk EXPORT spindriftTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES spindrift.h spindrift.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# Engine headers for plugins: include/spindrift/{core,strategies,plugins/sdk}/...
install(DIRECTORY ${PROJECT_SOURCE_DIR}/core/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/spindrift/core
  FILES_MATCHING PATTERN "*.h" PATTERN "*.cuh" PATTERN "api" EXCLUDE)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/strategies/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/spindrift/strategies
  FILES_MATCHING PATTERN "*.h")
install(FILES ${PROJECT_SOURCE_DIR}/plugins/sdk/spindrift_plugin.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/spindrift/plugins/sdk)
install(FILES ${PROJECT_SOURCE_DIR}/core/api/spindrift.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/spindrift/core/api)
install(TARGETS embed_example RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

include(CMakePackageConfigHelpers)
set(SPINDRIFT_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/spindrift)
install(EXPORT spindriftTargets NAMESPACE spindrift:: DESTINATION ${SPINDRIFT_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/spindriftConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/spindriftConfig.cmake INSTALL_DESTINATION ${SPINDRIFT_CMAKE_DIR}
  PATH_VARS CMAKE_INSTALL_LIBDIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/spindriftConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/spindriftConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/spindriftConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/plugins/sdk/SpindriftPlugin.cmake DESTINATION ${SPINDRIFT_CMAKE_DIR})
