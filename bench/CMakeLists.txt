add_executable(scene_bench scene_bench.cpp)
target_link_libraries(scene_bench PRIVATE spindrift_strategies spindrift_core)
# Ablation benchmark (issue 7): bench/ablation runs bench/configs/*.txt, measures timings,
# counts and quality (renders through spindrift_render) against the reference run.
add_library(ablation_quality STATIC ablation_quality.cpp)
target_link_libraries(ablation_quality PUBLIC spindrift_render spindrift_core)
target_include_directories(ablation_quality PUBLIC ${PROJECT_SOURCE_DIR})
add_executable(ablation ablation.cpp)
target_link_libraries(ablation PRIVATE ablation_quality spindrift_render spindrift_strategies spindrift_core
  CLI11::CLI11 fmt::fmt tomlplusplus::tomlplusplus)
target_compile_definitions(ablation PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(ablation PRIVATE -Wall -Wextra)
# The card's memory ceilings (issue 8), CUDA builds only.
if(SPINDRIFT_HAVE_CUDA)
  add_executable(bandwidth bandwidth.cu)
  target_link_libraries(bandwidth PRIVATE CUDA::cudart)
endif()
# Micro-benchmarks of the primitives (Google Benchmark; bench/micro/micro_main.cpp).
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(micro_bench micro/micro_main.cpp micro/micro_cpu.cpp)
  if(SPINDRIFT_HAVE_CUDA)
    target_sources(micro_bench PRIVATE micro/micro_cuda.cu)
    target_compile_options(micro_bench PRIVATE
      ${SPINDRIFT_CUDA_COMPILE_OPTIONS})
  endif()
  target_link_libraries(micro_bench PRIVATE spindrift_core benchmark::benchmark)
  target_compile_options(micro_bench PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
else()
  message(STATUS "Google Benchmark not found: bench/micro_bench is not built (apt-get install libbenchmark-dev)")
endif()
add_executable(warp_model warp_model.cpp)
target_link_libraries(warp_model PRIVATE spindrift_strategies spindrift_core)
# The adaptive scenes' walks over both grids, with finer search cells and whole rows per lane (32nd session).
add_executable(adaptive_model adaptive_model.cpp)
target_link_libraries(adaptive_model PRIVATE spindrift_strategies spindrift_core)
