cmake_minimum_required(VERSION 3.24)
project(spindrift VERSION 0.1.0 LANGUAGES C CXX)

# C++20 everywhere. Set as a flag rather than CMAKE_CXX_STANDARD: CMake < 3.27 would
# carry CXX_STANDARD=20 over to CUDA sources as a "CUDA20" dialect it cannot spell.
add_compile_options("$<$<COMPILE_LANGUAGE:CXX>:-std=c++20>")
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(SPINDRIFT_CUDA "Build the CUDA backend when nvcc is found" ON)
option(SPINDRIFT_TESTS "Build the tests" ON)
# AddressSanitizer + UndefinedBehaviorSanitizer for the CPU backend (configure with
# -DSPINDRIFT_CUDA=OFF); any report aborts the test (see docs/reliability.md).
option(SPINDRIFT_SANITIZE "Build with ASan and UBSan (CPU backend)" OFF)
if(SPINDRIFT_SANITIZE)
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=address,undefined>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-sanitize-recover=undefined>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-omit-frame-pointer>)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer targets over the scene loader and the --set parser (clang++ only), fuzz/.
option(SPINDRIFT_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

# --- CUDA backend: built whenever nvcc is found, also on machines without a GPU.
set(SPINDRIFT_HAVE_CUDA OFF)
if(SPINDRIFT_CUDA)
  include(CheckLanguage)
  if(NOT CMAKE_CUDA_COMPILER AND EXISTS /usr/local/cuda/bin/nvcc)
    set(CMAKE_CUDA_COMPILER /usr/local/cuda/bin/nvcc)
  endif()
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90-real 90-virtual)  # sm_90 SASS plus PTX
    endif()
    enable_language(CUDA)
    # CMake < 3.27 does not know the CUDA20 dialect for nvcc: pass it directly.
    string(APPEND CMAKE_CUDA_FLAGS " -std=c++20")
    # nvcc's optimisation and ptxas work of one file in parallel threads: world_cuda.cu
    # (every pass for every lane count) compiles in 83 s instead of 111 s on 2 cores,
    # with the same registers, stack and spills for all 149 kernels (ptxas -v, nvcc 13.0;
    # docs/ARCHITECTURE.md, "Build time"). 0 = one thread per CPU, 1 = off.
    set(SPINDRIFT_CUDA_SPLIT_COMPILE 0 CACHE STRING "nvcc --split-compile threads (0 = all CPUs, 1 = off)")
    if(CMAKE_CUDA_COMPILER_VERSION VERSION_GREATER_EQUAL 12.1 AND NOT SPINDRIFT_CUDA_SPLIT_COMPILE STREQUAL "1")
      string(APPEND CMAKE_CUDA_FLAGS " --split-compile=${SPINDRIFT_CUDA_SPLIT_COMPILE}")
    endif()
    find_package(CUDAToolkit REQUIRED)
    set(SPINDRIFT_HAVE_CUDA ON)
    # What every target with .cu files of the engine compiles them with (core, strategies,
    # bench); the plugin SDK (plugins/sdk/SpindriftPlugin.cmake) spells it out for itself,
    # since it is installed and used outside this tree.
    set(SPINDRIFT_CUDA_COMPILE_OPTIONS
        "$<$<COMPILE_LANGUAGE:CUDA>:--extended-lambda;--expt-relaxed-constexpr;-diag-suppress;20012;-Xcompiler=-fopenmp>")
    # Approximate square roots and divisions (a few ulp instead of IEEE rounding) and
    # denormals flushed to zero in the CUDA code: the pair loops take a square root and a
    # division per neighbour, and the IEEE forms cost several instructions and a slow-path
    # branch each. H100, 36th session (bench/RESULTS.md): high_res 0.5152 -> 0.4575
    # ms/step, split_merge 0.2001 -> 0.1726, low_res 0.1254 -> 0.1118, 4M 3.216 -> 2.943;
    # the CPU/GPU parity suite passes (max position difference 0.0024 spacings after 200
    # steps, density 0.14 %). The CPU backend keeps IEEE arithmetic. OFF for IEEE on both.
    option(SPINDRIFT_CUDA_FAST_MATH "CUDA code with -prec-sqrt=false -prec-div=false -ftz=true" ON)
    if(SPINDRIFT_CUDA_FAST_MATH)
      list(APPEND SPINDRIFT_CUDA_COMPILE_OPTIONS "$<$<COMPILE_LANGUAGE:CUDA>:-prec-sqrt=false;-prec-div=false;-ftz=true>")
    endif()
  endif()
endif()
message(STATUS "Spindrift CUDA backend: ${SPINDRIFT_HAVE_CUDA}")

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Threads REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)

add_subdirectory(core)
add_subdirectory(strategies)
add_subdirectory(render)    # EGL screen-space surface detector and fluid renderer (issue 4)
add_subdirectory(plugins)   # plugin SDK, loader, example plugins (issue 6)
add_subdirectory(core/api)  # libspindrift, the C API and the install package (issue 6)
add_subdirectory(apps)
if(SPINDRIFT_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
if(SPINDRIFT_FUZZ)
  add_subdirectory(fuzz)
endif()
