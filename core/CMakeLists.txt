add_library(spindrift_core
  exec/backend.cpp
  config/params.cpp
  config/scene.cpp
  io/output.cpp
  io/background_writer.cpp
  sim/initial_state.cpp
  sim/world.cpp
  sim/world_cpu.cpp
  sim/probes.cpp
  strategy/registry.cpp
  sim/run.cpp
  sim/checkpoint.cpp
)
target_include_directories(spindrift_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(spindrift_core
  PUBLIC OpenMP::OpenMP_CXX Threads::Threads
  PRIVATE tomlplusplus::tomlplusplus fmt::fmt ${HDF5_C_LIBRARIES})
target_include_directories(spindrift_core PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_compile_options(spindrift_core PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
if(SPINDRIFT_HAVE_CUDA)
  target_sources(spindrift_core PRIVATE exec/backend_cuda.cu sim/world_cuda.cu)
  target_compile_definitions(spindrift_core PUBLIC SPINDRIFT_HAVE_CUDA=1)
  target_compile_options(spindrift_core PRIVATE
    ${SPINDRIFT_CUDA_COMPILE_OPTIONS})
  target_link_libraries(spindrift_core PUBLIC CUDA::cudart)
  set_target_properties(spindrift_core PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
endif()
