# An out-of-tree project using an installed Spindrift: a C program on the C API, a C++
# one on the RAII wrapper, and a plugin of its own built with spindrift_add_plugin.
cmake_minimum_required(VERSION 3.24)
project(spindrift_consumer LANGUAGES C CXX)
find_package(spindrift 0.1 REQUIRED)

add_executable(consumer main.c)
target_link_libraries(consumer PRIVATE spindrift::spindrift)
target_compile_definitions(consumer PRIVATE INSTALLED_PLUGIN_DIR="${spindrift_PLUGIN_DIR}")

add_executable(consumer_cpp main.cpp)
target_link_libraries(consumer_cpp PRIVATE spindrift::spindrift)
target_compile_features(consumer_cpp PRIVATE cxx_std_17)

spindrift_add_plugin(slab slab_plugin.cpp)  # -> libspindrift_slab.so
add_dependencies(consumer slab consumer_cpp)
