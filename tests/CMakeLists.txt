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
spindrift_test(test_multi_rate)
target_compile_definitions(test_multi_rate PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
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
# bench/ncu_table.py (issue 8's per-kernel table, 39th session) on a recorded ncu run of
# low_res on an H100 (tests/data/ncu_low_res_h100.txt, bench/results/s39_20261225/h100/):
# the density pass's pairs/s is 32,768 particles x 29.1 neighbours / 47.5 us = 2.01e10,
# its DRAM share of the 3,036 GB/s copy ceiling 0.0 %, and a file without ncu's summary is
# refused by name. Needs a Python 3 interpreter; without one the tests are not added.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME NcuTable.PairsPerSecondAndCeilingShareOfARecordedRun
    COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/bench/ncu_table.py
      ${CMAKE_CURRENT_SOURCE_DIR}/data/ncu_low_res_h100.txt --bandwidth ${CMAKE_CURRENT_SOURCE_DIR}/data/bandwidth_h100.txt)
  set_tests_properties(NcuTable.PairsPerSecondAndCeilingShareOfARecordedRun PROPERTIES LABELS "cpu"
    PASS_REGULAR_EXPRESSION "kernel time 131\\.5 us per step; DRAM ceiling 3036 GB/s.*\\| team DensityPassT<0> \\| 1 \\| 47\\.5 \\| 47\\.5 \\| 36\\.1 % \\| 0 \\| 0\\.0 % \\| 665 \\| 2\\.01e\\+10 \\|")
  add_test(NAME NcuTable.RefusesAFileWithoutAKernelSummary
    COMMAND sh -c "\"$0\" \"$1\" \"$2\"; echo \"exit status $?\"" ${Python3_EXECUTABLE}
      ${PROJECT_SOURCE_DIR}/bench/ncu_table.py ${CMAKE_CURRENT_SOURCE_DIR}/data/bandwidth_h100.txt)
  set_tests_properties(NcuTable.RefusesAFileWithoutAKernelSummary PROPERTIES LABELS "cpu"
    PASS_REGULAR_EXPRESSION "ncu_table: .*bandwidth_h100\\.txt holds no per-kernel summary.*exit status 2")
else()
  message(STATUS "No Python 3 interpreter: the NcuTable tests of bench/ncu_table.py are not added")
endif()
