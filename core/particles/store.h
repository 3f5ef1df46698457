// Structure-of-arrays particle store over one backend's memory, with a field registry.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/base/error.h"
#include "core/base/vec.h"
#include "core/memory/buffer.h"
#include "core/particles/fields.h"

namespace sph {

namespace detail {
template <int B>
struct Bytes {
  unsigned char b[B];
};
// One launch of the reorder: dst[k][i] = src[k][perm[i]] for up to kMaxJobs fields.
struct GatherFields {
  static constexpr int kMaxJobs = 8;
  struct Job {
    const unsigned char* src;
    unsigned char* dst;
    int bytes;  // 1, 4, 8 or 12
  };
  Job job[kMaxJobs];
  int njobs = 0;
  const uint32_t* perm;
  template <int B>
  SPH_HD SPH_INLINE static void move(const Job& j, uint32_t from, int to) {
    reinterpret_cast<Bytes<B>*>(j.dst)[to] = reinterpret_cast<const Bytes<B>*>(j.src)[from];
  }
  SPH_HD void operator()(int i) const {
    const uint32_t p = perm[i];
    for (int k = 0; k < njobs; ++k) {  // the same branch for every thread
      switch (job[k].bytes) {
        case 1: move<1>(job[k], p, i); break;
        case 4: move<4>(job[k], p, i); break;
        case 8: move<8>(job[k], p, i); break;
        default: move<12>(job[k], p, i); break;
      }
    }
  }
};
}  // namespace detail

template <class Exec>
class ParticleStore {
 public:
  ParticleStore() {
    static const FieldDesc core[kNumCoreFields] = {
        {"position", FieldType::Vec3, SplitPolicy::Core, MergePolicy::Core},
        {"velocity", FieldType::Vec3, SplitPolicy::Copy, MergePolicy::Core},
        {"mass", FieldType::F32, SplitPolicy::Core, MergePolicy::Core},
        {"h", FieldType::F32, SplitPolicy::Core, MergePolicy::Core},
        {"density", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average, true},
        {"pressure", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average, true},
        {"level", FieldType::I8, SplitPolicy::Core, MergePolicy::Core},
        {"state", FieldType::I8, SplitPolicy::Core, MergePolicy::Core},
        {"blend", FieldType::F32, SplitPolicy::Core, MergePolicy::Core},
        {"id", FieldType::I64, SplitPolicy::Core, MergePolicy::Core},
        {"born", FieldType::I32, SplitPolicy::Core, MergePolicy::Core},
        {"surface", FieldType::I8, SplitPolicy::Copy, MergePolicy::Zero},
        {"energy", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average},
        {"neighbors", FieldType::I32, SplitPolicy::Copy, MergePolicy::Average, true},
        {"decision", FieldType::I8, SplitPolicy::Zero, MergePolicy::Zero},
    };
    for (const auto& d : core) m_desc.push_back(d);
    m_data.resize(m_desc.size());
  }

  // Strategies register extra fields before allocate(); returns the field id.
  int register_field(const FieldDesc& d) {
    if (m_capacity) throw std::logic_error("register_field '" + d.name + "' after allocation");
    for (const auto& e : m_desc)
      if (e.name == d.name) throw ConfigError("particle field '" + d.name + "' registered twice");
    m_desc.push_back(d);
    m_data.emplace_back();
    return int(m_desc.size()) - 1;
  }
  // A field no pass of this world reads or writes (the adaptivity fields of a single-
  // scale world): not allocated, not moved by the reorder; get() and raw() return null.
  // Before allocate().
  void disable_field(int f) {
    if (m_capacity) throw std::logic_error("disable_field '" + m_desc[f].name + "' after allocation");
    m_disabled.resize(m_desc.size(), false);
    m_disabled[size_t(f)] = true;
  }
  bool field_enabled(int f) const { return size_t(f) >= m_disabled.size() || !m_disabled[size_t(f)]; }
  int find_field(const std::string& name) const {
    for (size_t i = 0; i < m_desc.size(); ++i)
      if (m_desc[i].name == name) return int(i);
    return -1;
  }

  void allocate(size_t capacity) {
    m_capacity = capacity;
    for (auto& t : m_reorder) t.clear();
    for (size_t f = 0; f < m_desc.size(); ++f) {
      if (!field_enabled(int(f))) continue;
      size_t b = field_type_bytes(m_desc[f].type);
      m_data[f].reserve(capacity * b, m_desc[f].name.c_str());
      if (!m_desc[f].transient) m_reorder[slot(b)].push_back(int(f));
    }
    // Scratch for the reorder, so that one launch moves several fields: at most
    // kScratch[c] arrays per element size, which sets the fewest launches (rounds) the
    // reorder needs; then, per size, only as many arrays as those rounds use (a
    // single-scale world's two 1-byte fields share one array over its two rounds).
    int rounds = 0;
    for (int c = 0; c < 4; ++c) {
      const int need = (int(m_reorder[c].size()) + kScratch[c] - 1) / kScratch[c];
      rounds = need > rounds ? need : rounds;
    }
    for (int c = 0; c < 4; ++c) {
      const int per_class = int(m_reorder[c].size());
      const int k = rounds ? (per_class + rounds - 1) / rounds : 0;
      m_scratch[c].clear();
      m_scratch[c].resize(size_t(k));
      for (auto& sb : m_scratch[c]) sb.reserve(capacity * kSlotBytes[c], "particle scratch (reorder)");
    }
    build_schedule();
  }

  size_t capacity() const { return m_capacity; }
  size_t num_fields() const { return m_desc.size(); }
  const FieldDesc& desc(int f) const { return m_desc[f]; }
  template <class T>
  T* get(int f) { return reinterpret_cast<T*>(m_data[f].data()); }
  template <class T>
  const T* get(int f) const { return reinterpret_cast<const T*>(m_data[f].data()); }
  void* raw(int f) { return m_data[f].data(); }

  // dst[i] = src[perm[i]] for every field but the transient ones, i < n (the reorder at
  // the start of a step). Fields go in rounds: each launch moves as many fields as there
  // are scratch arrays of their sizes, and each moved field swaps with its scratch.
  // The launches alternate direction from one call to the next (the schedule forwards,
  // then backwards): a swap sequence followed by its reverse restores every pointer, so
  // the arrays each field and scratch slot use repeat every two calls. (Always forwards,
  // a field chain of length n through one scratch array cycles with period n + 1, and the
  // periods of the size classes multiply: 12 steps for the core fields, 60 with the
  // Orthmann-Kolb fields.) World::step keys its recorded CUDA graphs by these pointers.
  void permute(const uint32_t* perm, int n) {
    const int nl = int(m_schedule.size());
    for (int k = 0; k < nl; ++k) {
      const Launch& l = m_schedule[size_t(m_backwards ? nl - 1 - k : k)];
      detail::GatherFields g{};
      g.perm = perm;
      for (int j = 0; j < l.njobs; ++j) {
        const Job& jb = l.job[j];
        g.job[j] = {m_data[jb.field].data(), m_scratch[jb.cls][jb.slot].data(), int(kSlotBytes[jb.cls])};
      }
      g.njobs = l.njobs;
      Exec::for_each("permute fields", n, g);
      for (int j = 0; j < l.njobs; ++j) m_data[l.job[j].field].swap(m_scratch[l.job[j].cls][l.job[j].slot]);
    }
    m_backwards = !m_backwards;
  }
  // The reorder's scratch as planes of one 32-bit word per particle, for data that lives
  // from one reorder to the next (performance.neighbor_list = "row_bits"): what a scratch
  // array holds after permute() is the fields' old order, which nothing reads, so its
  // bytes may be laid out anew: an array of B-byte elements is B / 4 planes of capacity
  // words (word i of plane k at base[k][i], coalesced). Fills up to max planes, the 4-,
  // 8- and 12-byte arrays giving one, two and three each; returns how many. The arrays
  // swap with the fields at every permute(), so call it after the step's reorder.
  int scratch_words(uint32_t** base, int max) {
    int n = 0;
    for (int c = 1; c < 4; ++c) {
      const size_t words = kSlotBytes[c] / 4;
      for (auto& b : m_scratch[c])
        for (size_t w = 0; w < words && n < max; ++w) base[n++] = reinterpret_cast<uint32_t*>(b.data()) + w * m_capacity;
    }
    return n;
  }
  // Every array the reorder reads or writes, fields then scratch, in a fixed order. The
  // reorder swaps fields with scratch arrays, so these pointers tell which arrays a step
  // will use (World::step keys its recorded CUDA graphs by them).
  void buffer_pointers(std::vector<const void*>& out) const {
    for (const auto& b : m_data) out.push_back(b.data());
    for (int c = 0; c < 4; ++c)
      for (const auto& b : m_scratch[c]) out.push_back(b.data());
  }
 private:
  static constexpr size_t kSlotBytes[4] = {1, 4, 8, 12};
  static constexpr int kScratch[4] = {2, 2, 1, 1};  // arrays per size: 1, 4, 8, 12 bytes
  static int slot(size_t bytes) { return bytes == 1 ? 0 : bytes == 4 ? 1 : bytes == 8 ? 2 : 3; }

  std::vector<FieldDesc> m_desc;
  std::vector<bool> m_disabled;  // per field, see disable_field (shorter: the rest enabled)
  // The reorder's launches (permute): which field moves through which scratch slot.
  struct Job {
    int field, cls, slot;
  };
  struct Launch {
    Job job[detail::GatherFields::kMaxJobs];
    int njobs = 0;
  };
  std::vector<Launch> m_schedule;
  bool m_backwards = false;
  // Rounds of at most one field per scratch slot and kMaxJobs per launch, as many fields
  // per launch as the slots allow; a slot is used at most once per launch.
  void build_schedule() {
    m_schedule.clear();
    m_backwards = false;
    size_t next[4] = {0, 0, 0, 0};
    for (;;) {
      Launch l;
      for (int c = 0; c < 4; ++c)
        for (size_t q = 0; q < m_scratch[c].size(); ++q) {
          if (next[c] >= m_reorder[c].size() || l.njobs == detail::GatherFields::kMaxJobs) break;
          l.job[l.njobs++] = Job{m_reorder[c][next[c]++], c, int(q)};
        }
      if (l.njobs == 0) break;
      m_schedule.push_back(l);
    }
  }
  std::vector<Buffer<unsigned char, Exec>> m_data;
  std::vector<Buffer<unsigned char, Exec>> m_scratch[4];  // per element size: 1, 4, 8, 12 bytes
  std::vector<int> m_reorder[4];  // the fields the reorder moves, per element size (allocate())
  size_t m_capacity = 0;
};

}  // namespace sph
