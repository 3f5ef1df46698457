# libFuzzer target (configure with CMAKE_CXX_COMPILER=clang++ and -DSPINDRIFT_FUZZ=ON),
# or use scripts/fuzz.sh, which builds it directly with clang++.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SPINDRIFT_FUZZ needs clang++ (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()
add_executable(fuzz_scene fuzz_scene.cpp ${PROJECT_SOURCE_DIR}/core/config/params.cpp
  ${PROJECT_SOURCE_DIR}/core/config/scene.cpp)
target_include_directories(fuzz_scene PRIVATE ${PROJECT_SOURCE_DIR})
# As in the release build: toml++ 3.3.0 asserts on "[#" before reporting a syntax error.
target_compile_definitions(fuzz_scene PRIVATE "TOML_ASSERT(expr)=((void)0)")
target_compile_options(fuzz_scene PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
target_link_options(fuzz_scene PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_scene PRIVATE tomlplusplus::tomlplusplus)
