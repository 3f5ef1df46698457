// CUDA side of the GL <-> CUDA hand-over used by the screen-space surface detector on
// the CUDA backend (gl_cuda_interop.cu, compiled by nvcc only in CUDA builds). Buffers are
// registered once (cudaGraphicsGLRegisterBuffer) and mapped around each copy, so the
// particle positions go from the core's device arrays into GL buffers, and the flags
// come back, without passing through the host. Every call needs the GL context current.
// All copies are on the legacy default stream, the stream of the core's kernels.
#pragma once
#include <cstddef>

namespace render::cuda_gl {

enum class Use { GlReads, GlWrites };  // WriteDiscard from CUDA's side / ReadOnly

// Returns an opaque cudaGraphicsResource_t; throws RenderError (with the CUDA error and
// the likely cause: the EGL display is not on this CUDA device) when registration fails.
void* register_buffer(unsigned gl_buffer, Use use, const char* what);
void unregister_buffer(void* res);  // ignores null
void copy_device_to_gl(void* res, const void* src, size_t bytes, const char* what);
void copy_gl_to_device(void* res, void* dst, size_t bytes, const char* what);

// Plain copies for the host-staging path and for reading the live counter.
void copy_to_host(void* dst, const void* src, size_t bytes, const char* what);
void copy_to_device(void* dst, const void* src, size_t bytes, const char* what);

}  // namespace render::cuda_gl
