# camera_lod: camera-distance level-of-detail split criterion (CPU and CUDA paths).
spindrift_add_plugin(camera_lod camera_lod/plugin.cpp camera_lod/camera_lod_cpu.cpp camera_lod/camera_lod_cuda.cu)
install(TARGETS camera_lod LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/spindrift/plugins)
