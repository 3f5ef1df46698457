# spindrift_add_plugin(<name> <sources>...)
#
# Builds a Spindrift strategy plugin: a MODULE library lib spindrift_<name>.so that the
# engine loads with [plugins] load = ["<name>"] (searched on --plugin-path and
# SPINDRIFT_PLUGIN_PATH) or by path. .cu sources are compiled when the CUDA language is
# enabled in the calling project (they then define SPINDRIFT_PLUGIN_HAVE_CUDA for every
# source of the plugin, so the entry point can register the CUDA strategies); without
# CUDA they are left out and only the CPU path is built. The plugin does not link the
# engine: it resolves the engine's symbols from the host that loads it. Its .cu files get
# the engine's CUDA arithmetic (approximate square roots and divisions, denormals
# flushed) unless SPINDRIFT_PLUGIN_IEEE_MATH is ON (or, in the Spindrift tree,
# SPINDRIFT_CUDA_FAST_MATH is OFF).
# Used in the Spindrift tree and, installed, through find_package(spindrift).
function(spindrift_add_plugin name)
  set(cxx_sources)
  set(cuda_sources)
  foreach(s IN LISTS ARGN)
    if(s MATCHES "\\.cu$")
      list(APPEND cuda_sources ${s})
    else()
      list(APPEND cxx_sources ${s})
    endif()
  endforeach()
  get_property(langs GLOBAL PROPERTY ENABLED_LANGUAGES)
  set(with_cuda OFF)
  if(cuda_sources AND "CUDA" IN_LIST langs)
    set(with_cuda ON)
  elseif(cuda_sources)
    message(STATUS "Spindrift plugin ${name}: CUDA is not enabled, building its CPU path only")
  endif()
  if(with_cuda)
    add_library(${name} MODULE ${cxx_sources} ${cuda_sources})
  else()
    add_library(${name} MODULE ${cxx_sources})
  endif()
  target_link_libraries(${name} PRIVATE spindrift::plugin_sdk)
  set_target_properties(${name} PROPERTIES
    PREFIX "lib" OUTPUT_NAME "spindrift_${name}"
    CXX_VISIBILITY_PRESET hidden CUDA_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  if(NOT CMAKE_CXX_FLAGS MATCHES "-std=")
    target_compile_options(${name} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-std=c++20>)
  endif()
  if(with_cuda)
    target_compile_definitions(${name} PRIVATE SPINDRIFT_PLUGIN_HAVE_CUDA=1)
    if(NOT CMAKE_CUDA_FLAGS MATCHES "-std=")
      target_compile_options(${name} PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-std=c++20>)
    endif()
    target_compile_options(${name} PRIVATE
      $<$<COMPILE_LANGUAGE:CUDA>:--extended-lambda --expt-relaxed-constexpr -diag-suppress 20012 -Xcompiler=-fopenmp>)
    # The engine's CUDA arithmetic (SPINDRIFT_CUDA_FAST_MATH, on by default): approximate
    # square roots and divisions, denormals flushed, so that a plugin's passes built on the
    # engine's kernels round as the engine's own do. SPINDRIFT_PLUGIN_IEEE_MATH=ON for IEEE;
    # inside the Spindrift tree, SPINDRIFT_CUDA_FAST_MATH=OFF turns it off for the plugins too.
    if(NOT SPINDRIFT_PLUGIN_IEEE_MATH AND (NOT DEFINED SPINDRIFT_CUDA_FAST_MATH OR SPINDRIFT_CUDA_FAST_MATH))
      target_compile_options(${name} PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-prec-sqrt=false -prec-div=false -ftz=true>)
    endif()
    set_target_properties(${name} PROPERTIES CUDA_SEPARABLE_COMPILATION OFF CUDA_RUNTIME_LIBRARY Shared)
  endif()
endfunction()
