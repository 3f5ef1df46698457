// The micro-benchmark operations, written once over an execution backend (CpuExec or
// CudaExec) like the engine's passes, so that both backends time the same code:
// - sort: the engine's RadixSorter (CUB on the GPU) on n random (key, index) pairs with
//   the key bits the engine asks for (bits_for of the cell count) and with all 32;
//   each operation first restores the unsorted input (a device copy of 8 B per pair,
//   counted in the bytes);
// - scan: the engine's Scanner on n cell counts (exclusive sum and total);
// - kernels: the smoothing-kernel arithmetic of one neighbour pair (density weight,
//   pressure gradient and viscosity Laplacian, core/physics/kernels.h) for every
//   density kernel, at one scale, across scales (Eq. 6) and with "gather" densities;
//   32 pairs per thread from a hash, so no memory traffic; "hash only" is the loop's
//   own cost, to be subtracted.
#pragma once
#include <algorithm>
#include <random>
#include <string>
#include <vector>

#include "bench/micro/micro_suite.h"
#include "core/algo/sort_scan.h"
#include "core/memory/buffer.h"
#include "core/physics/kernels.h"

namespace sph::micro {

constexpr int kPairsPerThread = 32;
constexpr int kHashOnly = -1;  // the kernels case without any kernel

// Pair k of thread i: a distance in [0, max(hi, hj)) from an integer hash (Wang's).
struct KernelArithmeticPass {
  float hi, hj;
  int kind;  // DensityKernel plus the kMixed* flags, or kHashOnly
  float* out;
  SPH_HD static uint32_t hash(uint32_t s) {
    s = (s ^ 61u) ^ (s >> 16);
    s *= 9u;
    s ^= s >> 4;
    s *= 0x27d4eb2du;
    return s ^ (s >> 15);
  }
  SPH_HD void operator()(int i) const {
    const float hm = hi > hj ? hi : hj;
    float acc = 0.f;
    for (int k = 0; k < kPairsPerThread; ++k) {
      const float q = float(hash(uint32_t(i) * kPairsPerThread + uint32_t(k)) >> 8) * (1.f / 16777216.f);
      const float r = q * hm;
      const Vec3 d{0.6f * r, 0.8f * r, 0.f};
      if (kind == kHashOnly) {
        acc += r;
        continue;
      }
      acc += w_density_sum(r * r, hi, hj, kind) + dot(d, grad_pressure_avg(d, r, hi, hj, kind)) +
             lap_visc_avg(r, hi, hj);
    }
    out[i] = acc;  // kept, so that the compiler computes it
  }
};

template <class Exec>
struct SortState {
  Buffer<uint32_t, Exec> keys0, vals0, keys_in, vals_in, keys, vals;
  RadixSorter<Exec> sorter;
};
template <class Exec>
struct ScanState {
  Buffer<int, Exec> in, out, total;
  Scanner<Exec> scanner;
};
template <class Exec>
struct KernelState {
  Buffer<float, Exec> out;
};

template <class Exec>
std::vector<MicroCase> make_cases(const std::vector<int>& sizes) {
  std::vector<MicroCase> cases;
  const std::string be = sph::backend_name(Exec::backend);  // "cpu" or "cuda"
  auto sync = [] { Exec::sync(); };
  std::mt19937 rng(12345);
  for (int n : sizes) {
    // Sort: the engine's key bits for a grid of about 8 cells per particle (cells of
    // h/2, two levels), and all 32 bits.
    const int engine_bits = bits_for(uint64_t(n) * 8);
    for (int bits : {engine_bits, 32}) {
      auto s = std::make_shared<SortState<Exec>>();
      std::vector<uint32_t> k(n), v(n);
      std::uniform_int_distribution<uint32_t> key(0, bits == 32 ? 0xffffffffu : (1u << bits) - 1u);
      for (int i = 0; i < n; ++i) k[i] = key(rng), v[i] = uint32_t(i);
      s->keys0.upload(k, "keys");
      s->vals0.upload(v, "values");
      for (auto* b : {&s->keys_in, &s->vals_in, &s->keys, &s->vals}) b->reserve(n, "sort arrays");
      s->sorter.reserve(n);
      SortState<Exec>* p = s.get();
      MicroCase c;
      c.name = "sort/" + be + "/n:" + std::to_string(n) + "/bits:" + std::to_string(bits);
      c.unit = "keys";
      c.items = n;
      c.bytes = int64_t(n) * 8 * 3;  // the restore (read and write) and the sorted output
      c.op = [p, n, bits] {
        Exec::copy(p->keys_in.data(), p->keys0.data(), sizeof(uint32_t) * size_t(n));
        Exec::copy(p->vals_in.data(), p->vals0.data(), sizeof(uint32_t) * size_t(n));
        p->sorter.sort_pairs(p->keys_in.data(), p->vals_in.data(), p->keys.data(), p->vals.data(), n, bits);
      };
      c.sync = sync;
      c.keep = s;
      cases.push_back(std::move(c));
    }
    // Scan over the cell counts of the same grid (8 cells per particle, mostly 0 or 1).
    {
      const int cells = n * 8;
      auto s = std::make_shared<ScanState<Exec>>();
      std::vector<int> counts(cells, 0);
      std::uniform_int_distribution<int> cell(0, cells - 1);
      for (int i = 0; i < n; ++i) ++counts[cell(rng)];
      s->in.upload(counts, "counts");
      s->out.reserve(cells, "offsets");
      s->total.reserve(1, "total");
      s->scanner.reserve(cells);
      ScanState<Exec>* p = s.get();
      MicroCase c;
      c.name = "scan/" + be + "/cells:" + std::to_string(cells);
      c.unit = "values";
      c.items = cells;
      c.bytes = int64_t(cells) * 8;
      c.op = [p, cells] { p->scanner.exclusive_sum(p->in.data(), p->out.data(), cells, p->total.data()); };
      c.sync = sync;
      c.keep = s;
      cases.push_back(std::move(c));
    }
  }
  // Kernel arithmetic: one size (the largest), every kernel, one scale and two.
  const int threads = sizes.empty() ? 0 : *std::max_element(sizes.begin(), sizes.end());
  struct Variant {
    const char* name;
    int kind;
    float hj;  // hi = 1
  };
  const Variant variants[] = {
      {"hash_only", kHashOnly, 1.f},
      {"spiky", kDensitySpiky, 1.f},
      {"poly6", kDensityPoly6, 1.f},
      {"cubic", kDensityCubic, 1.f},
      {"spiky_eq6_mixed", kDensitySpiky, 2.f},
      {"cubic_eq6_mixed", kDensityCubic, 2.f},
      {"cubic_gather_mixed", kDensityCubic | kMixedGather, 2.f},
  };
  for (const Variant& var : variants) {
    if (threads <= 0) break;
    auto s = std::make_shared<KernelState<Exec>>();
    s->out.reserve(threads, "kernel sums");
    MicroCase c;
    c.name = "kernels/" + be + "/" + var.name;
    c.unit = "pairs";
    c.items = int64_t(threads) * kPairsPerThread;
    const KernelArithmeticPass pass{1.f, var.hj, var.kind, s->out.data()};
    c.op = [pass, threads] { Exec::for_each("micro kernels", threads, pass); };
    c.sync = sync;
    c.keep = s;
    cases.push_back(std::move(c));
  }
  return cases;
}

}  // namespace sph::micro
