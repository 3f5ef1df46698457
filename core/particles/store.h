// Structure-of-arrays particle store over one backend's memory, with a field registry.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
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
template <int B>
struct GatherBytes {
  const Bytes<B>* src;
  Bytes<B>* dst;
  const uint32_t* perm;
  SPH_HD void operator()(int i) const { dst[i] = src[perm[i]]; }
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
        {"density", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average},
        {"pressure", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average},
        {"level", FieldType::I8, SplitPolicy::Core, MergePolicy::Core},
        {"state", FieldType::I8, SplitPolicy::Core, MergePolicy::Core},
        {"blend", FieldType::F32, SplitPolicy::Core, MergePolicy::Core},
        {"id", FieldType::I64, SplitPolicy::Core, MergePolicy::Core},
        {"born", FieldType::I32, SplitPolicy::Core, MergePolicy::Core},
        {"surface", FieldType::I8, SplitPolicy::Copy, MergePolicy::Zero},
        {"energy", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average},
        {"neighbors", FieldType::I32, SplitPolicy::Copy, MergePolicy::Average},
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
  int find_field(const std::string& name) const {
    for (size_t i = 0; i < m_desc.size(); ++i)
      if (m_desc[i].name == name) return int(i);
    return -1;
  }

  void allocate(size_t capacity) {
    m_capacity = capacity;
    for (size_t f = 0; f < m_desc.size(); ++f) {
      size_t b = field_type_bytes(m_desc[f].type);
      m_data[f].reserve(capacity * b, m_desc[f].name.c_str());
      m_scratch[slot(b)].reserve(capacity * b, "particle scratch");
    }
  }

  size_t capacity() const { return m_capacity; }
  size_t num_fields() const { return m_desc.size(); }
  const FieldDesc& desc(int f) const { return m_desc[f]; }
  size_t bytes_per_particle() const {
    size_t b = 0;
    for (const auto& d : m_desc) b += field_type_bytes(d.type);
    return b;
  }

  template <class T>
  T* get(int f) { return reinterpret_cast<T*>(m_data[f].data()); }
  template <class T>
  const T* get(int f) const { return reinterpret_cast<const T*>(m_data[f].data()); }
  void* raw(int f) { return m_data[f].data(); }

  // dst[i] = src[perm[i]] for every field, i < n (the reorder at the start of a step).
  void permute(const uint32_t* perm, int n) {
    for (size_t f = 0; f < m_desc.size(); ++f) {
      auto& scratch = m_scratch[slot(field_type_bytes(m_desc[f].type))];
      gather_field(int(f), perm, n, scratch.data());
      m_data[f].swap(scratch);  // same element size, same capacity
    }
  }

 private:
  static int slot(size_t bytes) { return bytes == 1 ? 0 : bytes == 4 ? 1 : bytes == 8 ? 2 : 3; }
  void gather_field(int f, const uint32_t* perm, int n, unsigned char* dst) {
    const unsigned char* src = m_data[f].data();
    switch (field_type_bytes(m_desc[f].type)) {
      case 1: launch<1>(src, dst, perm, n); break;
      case 4: launch<4>(src, dst, perm, n); break;
      case 8: launch<8>(src, dst, perm, n); break;
      case 12: launch<12>(src, dst, perm, n); break;
      default: throw std::logic_error("unsupported field size");
    }
  }
  template <int B>
  void launch(const unsigned char* src, unsigned char* dst, const uint32_t* perm, int n) {
    detail::GatherBytes<B> k{reinterpret_cast<const detail::Bytes<B>*>(src), reinterpret_cast<detail::Bytes<B>*>(dst),
                             perm};
    Exec::for_each("permute fields", n, k);
  }

  std::vector<FieldDesc> m_desc;
  std::vector<Buffer<unsigned char, Exec>> m_data;
  Buffer<unsigned char, Exec> m_scratch[4];  // one per element size: 1, 4, 8, 12 bytes
  size_t m_capacity = 0;
};

}  // namespace sph
