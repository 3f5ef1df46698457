add_executable(spindrift spindrift.cpp)
target_link_libraries(spindrift PRIVATE spindrift_strategies spindrift_core CLI11::CLI11)
target_compile_definitions(spindrift PRIVATE SPINDRIFT_VERSION="${PROJECT_VERSION}")
