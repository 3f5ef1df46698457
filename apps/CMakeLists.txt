add_executable(spindrift spindrift.cpp)
target_link_libraries(spindrift PRIVATE spindrift_strategies spindrift_core CLI11::CLI11)
target_link_libraries(spindrift PRIVATE spindrift_render)  # screen_space detector, spindrift render (issue 4)
target_compile_definitions(spindrift PRIVATE SPINDRIFT_VERSION="${PROJECT_VERSION}")
# Plugins (issue 6): the loader, and the engine's symbols exported for the plugins.
target_link_libraries(spindrift PRIVATE spindrift_plugin_host)
set_target_properties(spindrift PROPERTIES ENABLE_EXPORTS ON)
