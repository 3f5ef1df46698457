# Built-in strategies (surface detectors, split criteria, blending schemes), registered
# by register_builtin_strategies() (builtin.h) for the CPU and, when built, CUDA backends.
add_library(spindrift_strategies builtin.cpp register_cpu.cpp)
target_link_libraries(spindrift_strategies PUBLIC spindrift_core)
target_compile_options(spindrift_strategies PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
if(SPINDRIFT_HAVE_CUDA)
  target_sources(spindrift_strategies PRIVATE register_cuda.cu)
  target_compile_options(spindrift_strategies PRIVATE
    ${SPINDRIFT_CUDA_COMPILE_OPTIONS})
  set_target_properties(spindrift_strategies PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
endif()
