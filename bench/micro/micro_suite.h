// The micro-benchmark cases (bench/micro): one primitive each, built the same way for
// every backend (micro_ops.h) and timed by Google Benchmark in micro_main.cpp. This
// header stays free of CUDA and of benchmark.h, so both compilers include it.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace sph::micro {

struct MicroCase {
  std::string name;            // "sort/cuda/n:274625/bits:18"
  std::string unit;            // what `items` counts: "keys", "values", "pairs"
  int64_t items = 0;           // per operation
  int64_t bytes = 0;           // moved to or from memory per operation (0: not reported)
  std::function<void()> op;    // one operation; asynchronous on the GPU
  std::function<void()> sync;  // waits until every operation issued has finished
  std::shared_ptr<void> keep;  // the buffers the operation works on
};

// The cases for the sizes given (particle counts); empty for a backend not built.
std::vector<MicroCase> cases_cpu(const std::vector<int>& sizes);
std::vector<MicroCase> cases_cuda(const std::vector<int>& sizes);
bool cuda_available();  // built with CUDA and a device present

}  // namespace sph::micro
