# Plugins and the C API (issue 6), included from tests/CMakeLists.txt.
find_package(Threads REQUIRED)

# test_plugins: the loader and the camera_lod example; the test executable is a plugin
# host, so it exports the engine's symbols (ENABLE_EXPORTS).
spindrift_test(test_plugins)
target_link_libraries(test_plugins PRIVATE spindrift_plugin_host)
set_target_properties(test_plugins PROPERTIES ENABLE_EXPORTS ON)
add_dependencies(test_plugins camera_lod bad_duplicate_builtin bad_duplicate_lod bad_throws bad_abi_mismatch
  bad_layout_mismatch bad_no_entry bad_missing_symbol bad_two_ids)
add_dependencies(test_plugins spindrift)
target_compile_definitions(test_plugins PRIVATE CAMERA_LOD_PLUGIN="$<TARGET_FILE:camera_lod>"
  BAD_PLUGIN_DIR="$<TARGET_FILE_DIR:bad_no_entry>" SPINDRIFT_BIN="$<TARGET_FILE:spindrift>")

# test_api: the C API, tested from C against libspindrift.
add_executable(test_api test_api.c)
target_link_libraries(test_api PRIVATE spindrift_lib m Threads::Threads)
add_dependencies(test_api camera_lod)
target_compile_definitions(test_api PRIVATE CAMERA_LOD_PLUGIN="$<TARGET_FILE:camera_lod>")
add_test(NAME test_api COMMAND test_api)
set_tests_properties(test_api PROPERTIES LABELS "cpu" TIMEOUT 300)
if(SPINDRIFT_HAVE_CUDA)  # the same checks on the CUDA backend
  add_test(NAME test_api_cuda COMMAND test_api cuda)
  set_tests_properties(test_api_cuda PROPERTIES LABELS "gpu" TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# test_api_cpp: the C++ wrapper, and the readout against World::snapshot (libspindrift only).
add_executable(test_api_cpp test_api.cpp)
target_link_libraries(test_api_cpp PRIVATE spindrift_lib GTest::gtest_main OpenMP::OpenMP_CXX)
target_include_directories(test_api_cpp PRIVATE ${PROJECT_SOURCE_DIR})
gtest_discover_tests(test_api_cpp DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "cpu")

# test_install: cmake --install into a prefix in the build tree, then configure, build
# and run an out-of-tree project (tests/install/consumer) with find_package(spindrift).
add_test(NAME test_install COMMAND ${CMAKE_COMMAND}
  -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/install/consumer
  -DWORK_DIR=${PROJECT_BINARY_DIR}/install-test -DGENERATOR=${CMAKE_GENERATOR} -DSANITIZE=${SPINDRIFT_SANITIZE}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_install_test.cmake)
set_tests_properties(test_install PROPERTIES LABELS "cpu" TIMEOUT 900)

# test_api_gl: the OpenGL buffer path with a real headless EGL context (skips without EGL).
find_package(OpenGL COMPONENTS OpenGL EGL)
if(OpenGL_EGL_FOUND AND TARGET OpenGL::EGL)
  add_executable(test_api_gl test_api_gl.cpp)
  target_link_libraries(test_api_gl PRIVATE spindrift_lib GTest::gtest_main OpenGL::EGL)
  gtest_discover_tests(test_api_gl DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "cpu")
endif()

# test_api_dlopen: libspindrift dlopened RTLD_LOCAL (as game engines do) still hosts plugins.
add_executable(test_api_dlopen test_api_dlopen.c)
target_include_directories(test_api_dlopen PRIVATE ${PROJECT_SOURCE_DIR}/core/api)
target_link_libraries(test_api_dlopen PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(test_api_dlopen spindrift_lib camera_lod)
target_compile_definitions(test_api_dlopen PRIVATE CAMERA_LOD_PLUGIN="$<TARGET_FILE:camera_lod>"
  SPINDRIFT_LIB="$<TARGET_FILE:spindrift_lib>")
add_test(NAME test_api_dlopen COMMAND test_api_dlopen)
set_tests_properties(test_api_dlopen PROPERTIES LABELS "cpu" TIMEOUT 300)

# test_plugins_gpu (label gpu): camera_lod's CUDA path against its CPU path.
if(SPINDRIFT_HAVE_CUDA)
  add_executable(test_plugins_gpu test_plugins_gpu.cpp)
  target_link_libraries(test_plugins_gpu PRIVATE spindrift_plugin_host spindrift_strategies spindrift_core
    GTest::gtest_main)
  set_target_properties(test_plugins_gpu PROPERTIES ENABLE_EXPORTS ON)
  add_dependencies(test_plugins_gpu camera_lod)
  target_compile_definitions(test_plugins_gpu PRIVATE CAMERA_LOD_PLUGIN="$<TARGET_FILE:camera_lod>")
  gtest_discover_tests(test_plugins_gpu DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "gpu")
endif()
