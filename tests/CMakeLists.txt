find_package(GTest REQUIRED)
include(GoogleTest)
function(spindrift_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE spindrift_strategies spindrift_core GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "cpu")
endfunction()
foreach(t test_kernels test_neighbors test_config test_output)
  spindrift_test(${t})
endforeach()
# The distance pretest of the search (SPH_PRETEST, core/base/macros.h; off by default)
# compiled in, so that test_neighbors checks it: the same neighbours in the same order
# as the plain search, for every lane, and fewer calls of the pair body.
target_compile_definitions(test_neighbors PRIVATE SPH_PRETEST=1)
# The neighbour-search tests again with each row prefetch of the search compiled in
# (SPH_ROW_PREFETCH = 1 or 2, core/base/macros.h): every variant is checked against
# brute force (with the pretest too).
foreach(p 1 2)
  add_executable(test_neighbors_prefetch${p} test_neighbors.cpp)
  target_link_libraries(test_neighbors_prefetch${p} PRIVATE spindrift_strategies spindrift_core GTest::gtest_main)
  target_compile_definitions(test_neighbors_prefetch${p} PRIVATE SPH_ROW_PREFETCH=${p} SPH_PRETEST=1)
  gtest_discover_tests(test_neighbors_prefetch${p} TEST_PREFIX "row_prefetch${p}." DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "cpu")
endforeach()
# The queued pretest (SPH_PRETEST=2) with a queue of 4, so that the bursts at a full
# queue, at the warp vote and at the end all run: the same neighbours in the same order.
add_executable(test_neighbors_queue test_neighbors.cpp)
target_link_libraries(test_neighbors_queue PRIVATE spindrift_strategies spindrift_core GTest::gtest_main)
target_compile_definitions(test_neighbors_queue PRIVATE SPH_PRETEST=2 SPH_QUEUE=4)
gtest_discover_tests(test_neighbors_queue TEST_PREFIX "queue." DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "cpu")
spindrift_test(test_physics)
target_compile_definitions(test_physics PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
spindrift_test(test_cli)
add_dependencies(test_cli spindrift)
target_compile_definitions(test_cli PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SPINDRIFT_BIN="$<TARGET_FILE:spindrift>")
add_executable(test_gpu_parity test_gpu_parity.cpp)
target_link_libraries(test_gpu_parity PRIVATE spindrift_strategies spindrift_core GTest::gtest_main)
target_compile_definitions(test_gpu_parity PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_gpu_parity DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "gpu")
# The physics and neighbour tests also run on the GPU machine as part of "ctest -L gpu".
spindrift_test(test_adaptivity)
target_compile_definitions(test_adaptivity PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
spindrift_test(test_strategies)
spindrift_test(test_blending)
target_compile_definitions(test_blending PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
spindrift_test(test_soak)
target_compile_definitions(test_soak PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(test_soak_gpu test_soak.cpp)
target_link_libraries(test_soak_gpu PRIVATE spindrift_strategies spindrift_core GTest::gtest_main)
target_compile_definitions(test_soak_gpu PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SOAK_GPU=1)
gtest_discover_tests(test_soak_gpu DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "gpu")
spindrift_test(test_reliability)
add_dependencies(test_reliability spindrift)
target_link_libraries(test_reliability PRIVATE ${HDF5_C_LIBRARIES})
target_compile_definitions(test_reliability PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SPINDRIFT_BIN="$<TARGET_FILE:spindrift>")
# render/ (issue 4): the screen-space detector and fluid renderer on EGL (Mesa llvmpipe
# in CI, NVIDIA on the GPU machine); render_egl_probe is run with EGL broken on purpose.
add_executable(render_egl_probe render_egl_probe.cpp)
target_link_libraries(render_egl_probe PRIVATE spindrift_render spindrift_core)
spindrift_test(test_render)
target_link_libraries(test_render PRIVATE spindrift_render)
add_dependencies(test_render render_egl_probe)
target_compile_definitions(test_render PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RENDER_EGL_PROBE="$<TARGET_FILE:render_egl_probe>")
if(SPINDRIFT_HAVE_CUDA)  # GPU machine only: interop against host staging, detector cost
  add_executable(test_render_gpu test_render_gpu.cpp)
  target_link_libraries(test_render_gpu PRIVATE spindrift_render spindrift_strategies spindrift_core GTest::gtest_main)
  target_compile_definitions(test_render_gpu PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(test_render_gpu DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "gpu")
endif()
# Plugins and the C API (issue 6): test_plugins, test_api, test_api_cpp, test_install.
include(${CMAKE_CURRENT_SOURCE_DIR}/embedding.cmake)
# Ablation benchmark (issue 7): quality measures on synthetic cases, and bench/ablation on
# bench/configs/ci_smoke.txt (CPU) checked against its stats.csv and against spindrift run.
spindrift_test(test_ablation)
target_link_libraries(test_ablation PRIVATE ablation_quality spindrift_render)
add_dependencies(test_ablation ablation spindrift)
target_compile_definitions(test_ablation PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ABLATION_BIN="$<TARGET_FILE:ablation>" SPINDRIFT_BIN="$<TARGET_FILE:spindrift>")
