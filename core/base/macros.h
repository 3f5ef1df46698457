// Spindrift: one source for CPU and GPU (pbrt-v4 style). Functions callable from
// kernels carry SPH_HD; under nvcc they become __host__ __device__.
#pragma once
#if defined(__CUDACC__)
#define SPH_HD __host__ __device__
#define SPH_INLINE __forceinline__
#else
#define SPH_HD
#define SPH_INLINE inline
#endif

// Unrolling of the candidate loop of the neighbour search (core/neighbors/grid.h) in
// device code: several candidates' loads in flight per thread. SPH_CANDIDATE_UNROLL is a
// build-time tuning knob (bench/gpu_tuning.sh compares values); 1 means no unrolling.
#ifndef SPH_CANDIDATE_UNROLL
#define SPH_CANDIDATE_UNROLL 1
#endif
// Row prefetch in the neighbour search (core/neighbors/grid.h): 1 loads the next row's
// cell offsets into registers before the current row's candidates are visited, 2
// prefetches the next row's offsets into L1 (no registers held); both visit the same
// candidates in the same order, in the searches and in the row-bits density pass's walk
// (GridView::for_each_candidate_rows). A build-time knob like the unrolling until a GPU has
// measured it; 0 is neither.
#ifndef SPH_ROW_PREFETCH
#define SPH_ROW_PREFETCH 0
#endif
#if SPH_ROW_PREFETCH != 0 && SPH_ROW_PREFETCH != 1 && SPH_ROW_PREFETCH != 2
#error "SPH_ROW_PREFETCH must be 0, 1 or 2"
#endif
// Distance pretest in the neighbour search (GridView::for_each_near): 1 tests a lane's
// candidates of a row against the search sphere first and calls the pair body only for
// the hits, so that a warp runs the body about as often as its busiest lane has pairs
// instead of whenever any lane has one (a team pass runs 12-14 of 32 threads of a warp
// on the H200, bench/RESULTS.md, 22nd session); 0 calls the body for every candidate
// (which tests the distance itself). Both give the same sums bit for bit: the same
// pairs in the same order (test_neighbors, built with 1, checks it). On the CPU backend
// 1 only costs (Split.ChildrenKeepTheWallMargin about 25 % slower, bench/RESULTS.md,
// 22nd session); on the GPU it is a build-time knob and stays off: no gain on the H100
// (24th session, bench/gpu_gather.sh pretest).
// 2 (queued) keeps a lane's hits across rows in a queue of SPH_QUEUE entries and runs
// the body for them in bursts (GridView::for_each_near): with cells of h / 2 a row holds
// a few candidates, too few for the per-row pretest to gather a burst. It stays off too:
// on the H200 (25th session, bench/gpu_gather.sh queue) it raises the active threads of
// high_res's team passes from 12.4 / 11.4 to 15.2 / 14.7 per warp but makes whole 2 s
// runs of high_res 3.6 % slower and split_merge 4.6 % faster with 16 entries (8: no gain).
#ifndef SPH_PRETEST
#define SPH_PRETEST 0
#endif
#if SPH_PRETEST != 0 && SPH_PRETEST != 1 && SPH_PRETEST != 2
#error "SPH_PRETEST must be 0, 1 or 2"
#endif
#ifndef SPH_QUEUE
#define SPH_QUEUE 16
#endif
#if SPH_QUEUE < 2
#error "SPH_QUEUE (the hit queue of SPH_PRETEST=2) needs at least 2 entries"
#endif
#define SPH_STR2(x) #x
#define SPH_STR(x) SPH_STR2(x)
#if defined(__CUDA_ARCH__)
#define SPH_UNROLL_CANDIDATES _Pragma(SPH_STR(unroll SPH_CANDIDATE_UNROLL))
#else
#define SPH_UNROLL_CANDIDATES
#endif
