// A grow-only typed array in the memory space of an execution backend. Allocation
// happens at setup (capacity); a steady-state step never allocates.
#pragma once
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace sph {

// Live bytes of the buffers that belong to a tally (World::device_bytes(): every array a
// world holds, CUB's temporary storage and strategies' buffers included, counted instead
// of estimated). A buffer joins the tally in scope on its thread when it first allocates
// and keeps it: later growth and its destruction update that tally, and a swap exchanges
// tallies with the allocations. The tally must outlive its buffers.
struct AllocTally {
  size_t bytes = 0;
  // Live bytes per buffer name (the `what` of reserve()), in the order first seen.
  std::vector<std::pair<std::string, size_t>> parts;
  int part(const char* what) {
    for (size_t k = 0; k < parts.size(); ++k)
      if (parts[k].first == what) return int(k);
    parts.emplace_back(what, 0);
    return int(parts.size()) - 1;
  }
  void add(int part, size_t b) {
    bytes += b;
    parts[size_t(part)].second += b;
  }
  void sub(int part, size_t b) {
    bytes -= b;
    parts[size_t(part)].second -= b;
  }
};
inline thread_local AllocTally* g_alloc_tally = nullptr;
class ScopedAllocTally {
 public:
  explicit ScopedAllocTally(AllocTally& t) : m_prev(g_alloc_tally) { g_alloc_tally = &t; }
  ~ScopedAllocTally() { g_alloc_tally = m_prev; }
  ScopedAllocTally(const ScopedAllocTally&) = delete;
  ScopedAllocTally& operator=(const ScopedAllocTally&) = delete;

 private:
  AllocTally* m_prev;
};

template <class T, class Exec>
class Buffer {
 public:
  Buffer() = default;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept { swap(o); }
  Buffer& operator=(Buffer&& o) noexcept { swap(o); return *this; }
  ~Buffer() {
    Exec::free(m_ptr);
    if (m_tally) m_tally->sub(m_part, m_cap * sizeof(T));
  }

  // Grows to at least n elements (contents are not preserved on growth).
  void reserve(size_t n, const char* what) {
    if (n <= m_cap) return;
    Exec::free(m_ptr);
    m_ptr = nullptr;
    if (m_tally) m_tally->sub(m_part, m_cap * sizeof(T));
    m_cap = 0;
    m_ptr = static_cast<T*>(Exec::alloc(n * sizeof(T), what));
    if (!m_tally && g_alloc_tally) {
      m_tally = g_alloc_tally;
      m_part = m_tally->part(what);
    }
    if (m_tally) m_tally->add(m_part, n * sizeof(T));
    m_cap = n;
  }
  T* data() { return m_ptr; }
  const T* data() const { return m_ptr; }
  size_t capacity() const { return m_cap; }
  void swap(Buffer& o) noexcept {
    std::swap(m_ptr, o.m_ptr);
    std::swap(m_cap, o.m_cap);
    std::swap(m_tally, o.m_tally);
    std::swap(m_part, o.m_part);
  }

  void upload(const std::vector<T>& v, const char* what = "uploaded array") {
    reserve(v.size(), what);
    Exec::from_host(m_ptr, v.data(), v.size() * sizeof(T));
  }
  std::vector<T> download(size_t n) const {
    std::vector<T> v(n);
    Exec::to_host(v.data(), m_ptr, n * sizeof(T));
    return v;
  }
  void fill_zero(size_t n) { Exec::fill_bytes(m_ptr, 0, n * sizeof(T)); }

 private:
  T* m_ptr = nullptr;
  size_t m_cap = 0;
  AllocTally* m_tally = nullptr;
  int m_part = 0;  // index into m_tally->parts
};

}  // namespace sph
