// OpenGL 4.5 core declarations. The entry points are linked directly from libglvnd's
// libOpenGL.so, which dispatches to whichever vendor library EGL picked (NVIDIA or
// Mesa), so no loader is needed and the same binary runs on both.
#pragma once
#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>
