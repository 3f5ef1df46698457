// bench/micro: Google Benchmark micro-benchmarks of the engine's primitives (the house
// style's "micro" benchmarks; whole steps are scene_bench's). Each case times one
// operation: `batch` operations are issued, then the backend is waited for, and the
// mean is the iteration's time (manual time), so a GPU case's launch is counted but
// not one synchronisation per operation.
//   build/bench/micro_bench [--backend cpu|cuda|all] [--sizes 32768,274625,4194304]
//                           [--batch N] [Google Benchmark flags, e.g.
//                            --benchmark_filter=sort --benchmark_format=csv]
// Reports items/s (keys, values or pairs per second) and bytes/s where they apply.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/micro/micro_suite.h"

namespace {

using sph::micro::MicroCase;

std::vector<int> parse_sizes(const std::string& s) {
  std::vector<int> v;
  std::stringstream in(s);
  std::string tok;
  while (std::getline(in, tok, ',')) {
    char* end = nullptr;
    const long n = std::strtol(tok.c_str(), &end, 10);
    if (tok.empty() || *end != '\0' || n < 1 || n > (1L << 27))
      throw std::invalid_argument("--sizes: '" + tok + "' is not a particle count between 1 and 134217728");
    v.push_back(int(n));
  }
  if (v.empty()) throw std::invalid_argument("--sizes: give at least one particle count, e.g. --sizes 274625");
  return v;
}

void run_case(benchmark::State& st, const MicroCase* c, int batch) {
  c->op();  // warm-up (first-touch pages, lazy kernel loading)
  c->sync();
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < batch; ++k) c->op();
    c->sync();
    const std::chrono::duration<double> dt = std::chrono::steady_clock::now() - t0;
    st.SetIterationTime(dt.count() / batch);
  }
  st.SetItemsProcessed(st.iterations() * c->items);
  if (c->bytes > 0) st.SetBytesProcessed(st.iterations() * c->bytes);
  st.SetLabel(c->unit);
}

}  // namespace

int main(int argc, char** argv) {
  std::string backend = "all", sizes_arg = "32768,274625,4194304";
  int batch = 10;
  std::vector<char*> rest{argv[0]};
  for (int a = 1; a < argc; ++a) {
    const std::string s = argv[a];
    auto value = [&](const char* flag) -> std::string {
      if (a + 1 >= argc) {
        std::fprintf(stderr, "micro_bench: %s needs a value\n", flag);
        std::exit(2);
      }
      return argv[++a];
    };
    if (s == "--backend") backend = value("--backend");
    else if (s == "--sizes") sizes_arg = value("--sizes");
    else if (s == "--batch") batch = std::atoi(value("--batch").c_str());
    else rest.push_back(argv[a]);
  }
  if (backend != "cpu" && backend != "cuda" && backend != "all") {
    std::fprintf(stderr, "micro_bench: --backend must be cpu, cuda or all, not '%s'\n", backend.c_str());
    return 2;
  }
  if (batch < 1) {
    std::fprintf(stderr, "micro_bench: --batch must be at least 1\n");
    return 2;
  }
  std::vector<int> sizes;
  try {
    sizes = parse_sizes(sizes_arg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "micro_bench: %s\n", e.what());
    return 2;
  }
  std::vector<MicroCase> cases;
  try {
    if (backend != "cuda") cases = sph::micro::cases_cpu(sizes);
    if (backend != "cpu") {
      if (sph::micro::cuda_available()) {
        for (auto& c : sph::micro::cases_cuda(sizes)) cases.push_back(std::move(c));
      } else if (backend == "cuda") {
        std::fprintf(stderr, "micro_bench: --backend cuda, but no CUDA device (or a build without CUDA)\n");
        return 2;
      }
    }
  } catch (const std::exception& e) {  // out of memory for the sizes asked, for instance
    std::fprintf(stderr, "micro_bench: cannot set up the cases: %s (try smaller --sizes)\n", e.what());
    return 1;
  }
  for (const MicroCase& c : cases)
    benchmark::RegisterBenchmark(c.name.c_str(), run_case, &c, batch)->UseManualTime()->Unit(benchmark::kMicrosecond);
  int gargc = int(rest.size());
  benchmark::Initialize(&gargc, rest.data());
  if (benchmark::ReportUnrecognizedArguments(gargc, rest.data())) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
