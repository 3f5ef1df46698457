# Headless OpenGL (EGL) rendering: the screen-space surface detector ("screen_space")
# and the screen-space fluid renderer. GL entry points come from libglvnd's libOpenGL,
# the context from libEGL (NVIDIA's EGL on the GPU machine, Mesa surfaceless elsewhere).
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)  # camera frames and view matrices (camera_math.h)
find_path(STB_INCLUDE_DIR stb/stb_image_write.h)
if(NOT STB_INCLUDE_DIR)
  message(FATAL_ERROR "render: stb/stb_image_write.h not found; install libstb-dev (scripts/deps.sh)")
endif()
add_library(spindrift_render
  egl_context.cpp
  gl_util.cpp
  screen_space_detector.cpp
  fluid_renderer.cpp
  render_output.cpp
)
target_link_libraries(spindrift_render
  PUBLIC spindrift_core OpenGL::OpenGL OpenGL::EGL Eigen3::Eigen
  PRIVATE fmt::fmt)
target_include_directories(spindrift_render PUBLIC ${STB_INCLUDE_DIR})  # stb is header-only (tests read PNGs back)
target_compile_options(spindrift_render PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
if(SPINDRIFT_HAVE_CUDA)
  target_sources(spindrift_render PRIVATE gl_cuda_interop.cu)
  set_target_properties(spindrift_render PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
  target_link_libraries(spindrift_render PUBLIC CUDA::cudart)
endif()
