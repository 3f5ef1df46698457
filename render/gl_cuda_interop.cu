// CUDA-OpenGL interop for the screen-space detector (see gl_cuda_interop.h).
#include <cuda_runtime.h>
// cuda_gl_interop.h needs the GL types; GL/gl.h is enough here (no GL call is made).
#include <GL/gl.h>
#include <cuda_gl_interop.h>

#include <string>

#include "render/egl_context.h"
#include "render/gl_cuda_interop.h"

namespace render::cuda_gl {
namespace {

void check(cudaError_t e, const char* op, const char* what) {
  if (e == cudaSuccess) return;
  throw RenderError(std::string("render: ") + op + " (" + what + ") failed: " + cudaGetErrorName(e) + ": " +
                    cudaGetErrorString(e));
}

void* map(void* res, size_t bytes, const char* what) {
  auto r = static_cast<cudaGraphicsResource_t>(res);
  check(cudaGraphicsMapResources(1, &r, 0), "cudaGraphicsMapResources", what);
  void* p = nullptr;
  size_t size = 0;
  cudaError_t e = cudaGraphicsResourceGetMappedPointer(&p, &size, r);
  if (e == cudaSuccess && size < bytes) e = cudaErrorInvalidValue;
  if (e != cudaSuccess) {
    cudaGraphicsUnmapResources(1, &r, 0);
    check(e, "cudaGraphicsResourceGetMappedPointer (buffer smaller than the copy?)", what);
  }
  return p;
}

void unmap(void* res, const char* what) {
  auto r = static_cast<cudaGraphicsResource_t>(res);
  check(cudaGraphicsUnmapResources(1, &r, 0), "cudaGraphicsUnmapResources", what);
}

}  // namespace

void* register_buffer(unsigned gl_buffer, Use use, const char* what) {
  cudaGraphicsResource_t r = nullptr;
  unsigned flags = use == Use::GlReads ? cudaGraphicsRegisterFlagsWriteDiscard : cudaGraphicsRegisterFlagsReadOnly;
  cudaError_t e = cudaGraphicsGLRegisterBuffer(&r, GLuint(gl_buffer), flags);
  if (e != cudaSuccess)
    throw RenderError(std::string("render: cudaGraphicsGLRegisterBuffer (") + what + ") failed: " +
                      cudaGetErrorName(e) + ": " + cudaGetErrorString(e) +
                      ". The OpenGL context is probably not on this CUDA device (for example Mesa's llvmpipe "
                      "was picked because the NVIDIA EGL vendor library is missing); set "
                      "strategies.surface.transfer = \"host\" to copy through the host instead");
  return r;
}

void unregister_buffer(void* res) {
  if (res) cudaGraphicsUnregisterResource(static_cast<cudaGraphicsResource_t>(res));
}

void copy_device_to_gl(void* res, const void* src, size_t bytes, const char* what) {
  void* p = map(res, bytes, what);
  cudaError_t e = cudaMemcpy(p, src, bytes, cudaMemcpyDeviceToDevice);
  unmap(res, what);
  check(e, "cudaMemcpy device to GL buffer", what);
}

void copy_gl_to_device(void* res, void* dst, size_t bytes, const char* what) {
  void* p = map(res, bytes, what);
  cudaError_t e = cudaMemcpy(dst, p, bytes, cudaMemcpyDeviceToDevice);
  unmap(res, what);
  check(e, "cudaMemcpy GL buffer to device", what);
}

void copy_to_host(void* dst, const void* src, size_t bytes, const char* what) {
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyDeviceToHost), "cudaMemcpy to host", what);
}

void copy_to_device(void* dst, const void* src, size_t bytes, const char* what) {
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyHostToDevice), "cudaMemcpy to device", what);
}

}  // namespace render::cuda_gl
