// The card's memory ceilings, for bench/RESULTS.md's "how far each kernel is from its
// floor" (issue 8): a large device-to-device copy (cudaMemcpy) and a streaming read
// kernel (float4 loads summed per thread), each the median of 20 timed repeats with CUDA
// events after a warm-up. Prints GB/s counting bytes read plus bytes written.
//   bench/bandwidth [MiB]   (default 2048)
#include <cuda_runtime.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {
void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) {
    std::fprintf(stderr, "error: %s: %s\n", what, cudaGetErrorString(e));
    std::exit(1);
  }
}
__global__ void read_kernel(const float4* __restrict__ in, size_t n, float* out) {
  float acc = 0.f;
  for (size_t i = blockIdx.x * size_t(blockDim.x) + threadIdx.x; i < n; i += size_t(gridDim.x) * blockDim.x) {
    const float4 v = __ldg(in + i);
    acc += v.x + v.y + v.z + v.w;
  }
  if (acc == 1234.5f) *out = acc;  // keeps the loads alive
}
template <class F>
double median_ms(F&& f) {
  cudaEvent_t a, b;
  check(cudaEventCreate(&a), "event");
  check(cudaEventCreate(&b), "event");
  for (int k = 0; k < 3; ++k) f();
  std::vector<float> t;
  for (int k = 0; k < 20; ++k) {
    check(cudaEventRecord(a), "record");
    f();
    check(cudaEventRecord(b), "record");
    check(cudaEventSynchronize(b), "sync");
    float ms = 0;
    check(cudaEventElapsedTime(&ms, a, b), "elapsed");
    t.push_back(ms);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  const size_t mib = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 2048;
  const size_t bytes = mib << 20;
  cudaDeviceProp prop{};
  check(cudaGetDeviceProperties(&prop, 0), "device properties");
  void *src = nullptr, *dst = nullptr;
  float* out = nullptr;
  check(cudaMalloc(&src, bytes), "cudaMalloc");
  check(cudaMalloc(&dst, bytes), "cudaMalloc");
  check(cudaMalloc(&out, sizeof(float)), "cudaMalloc");
  check(cudaMemset(src, 0, bytes), "memset");
  const double copy_ms = median_ms([&] { check(cudaMemcpyAsync(dst, src, bytes, cudaMemcpyDeviceToDevice), "copy"); });
  const size_t n4 = bytes / 16;
  const int grid = prop.multiProcessorCount * 8;
  const double read_ms = median_ms([&] { read_kernel<<<grid, 256>>>(static_cast<const float4*>(src), n4, out); });
  check(cudaGetLastError(), "read kernel");
  std::printf("device %s, %d SMs, %zu MiB buffers\n", prop.name, prop.multiProcessorCount, mib);
  std::printf("d2d copy: %.3f ms, %.0f GB/s (read + write)\n", copy_ms, 2.0 * bytes / (copy_ms * 1e6));
  std::printf("stream read (float4): %.3f ms, %.0f GB/s\n", read_ms, double(bytes) / (read_ms * 1e6));
  cudaFree(src);
  cudaFree(dst);
  cudaFree(out);
  return 0;
}
