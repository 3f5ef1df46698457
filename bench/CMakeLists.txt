add_executable(scene_bench scene_bench.cpp)
target_link_libraries(scene_bench PRIVATE spindrift_strategies spindrift_core)
# Ablation benchmark (issue 7): bench/ablation runs bench/configs/*.txt, measures timings,
# counts and quality (renders through spindrift_render) against the reference run.
add_library(ablation_quality STATIC ablation_quality.cpp)
target_link_libraries(ablation_quality PUBLIC spindrift_render spindrift_core)
target_include_directories(ablation_quality PUBLIC ${PROJECT_SOURCE_DIR})
add_executable(ablation ablation.cpp)
target_link_libraries(ablation PRIVATE ablation_quality spindrift_render spindrift_strategies spindrift_core
  CLI11::CLI11 fmt::fmt)
target_compile_definitions(ablation PRIVATE SPINDRIFT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(ablation PRIVATE -Wall -Wextra)
# The card's memory ceilings (issue 8), CUDA builds only.
if(SPINDRIFT_HAVE_CUDA)
  add_executable(bandwidth bandwidth.cu)
  target_link_libraries(bandwidth PRIVATE CUDA::cudart)
endif()
