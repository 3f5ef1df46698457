# ctest driver for test_install: install the build tree into WORK_DIR/prefix, then
# configure, build and run the out-of-tree consumer against it (find_package(spindrift)).
# Inputs: BUILD_DIR, SOURCE_DIR, WORK_DIR, GENERATOR.
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message(STATUS "${ARGN}\n${out}${err}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}")
  endif()
endfunction()
run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
foreach(f include/spindrift.h include/spindrift.hpp include/spindrift/plugins/sdk/spindrift_plugin.h
          include/spindrift/core/strategy/strategy.h lib/cmake/spindrift/spindriftConfig.cmake
          lib/cmake/spindrift/SpindriftPlugin.cmake lib/spindrift/plugins/libspindrift_camera_lod.so)
  if(NOT EXISTS ${prefix}/${f})
    # lib may be lib64 on some systems
    string(REPLACE "lib/" "lib64/" f64 "${f}")
    if(NOT EXISTS ${prefix}/${f64})
      message(FATAL_ERROR "not installed: ${prefix}/${f}")
    endif()
  endif()
endforeach()
# A sanitizer build of the engine needs an instrumented consumer (the ASan runtime must
# come first in the program's library list).
set(san_flags)
if(SANITIZE)
  set(f "-fsanitize=address,undefined")
  set(san_flags "-DCMAKE_C_FLAGS=${f}" "-DCMAKE_CXX_FLAGS=${f}" "-DCMAKE_EXE_LINKER_FLAGS=${f}"
                "-DCMAKE_SHARED_LINKER_FLAGS=${f}" "-DCMAKE_MODULE_LINKER_FLAGS=${f}")
endif()
run(${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR}/build -G ${GENERATOR} -DCMAKE_BUILD_TYPE=Release
    -DCMAKE_PREFIX_PATH=${prefix} ${san_flags})
run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
run(${WORK_DIR}/build/consumer ${WORK_DIR}/build)
