// A grow-only typed array in the memory space of an execution backend. Allocation
// happens at setup (capacity); a steady-state step never allocates.
#pragma once
#include <cstddef>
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
    if (m_tally) m_tally->bytes -= m_cap * sizeof(T);
  }

  // Grows to at least n elements (contents are not preserved on growth).
  void reserve(size_t n, const char* what) {
    if (n <= m_cap) return;
    Exec::free(m_ptr);
    m_ptr = nullptr;
    if (m_tally) m_tally->bytes -= m_cap * sizeof(T);
    m_cap = 0;
    m_ptr = static_cast<T*>(Exec::alloc(n * sizeof(T), what));
    if (!m_tally) m_tally = g_alloc_tally;
    if (m_tally) m_tally->bytes += n * sizeof(T);
    m_cap = n;
  }
  T* data() { return m_ptr; }
  const T* data() const { return m_ptr; }
  size_t capacity() const { return m_cap; }
  void swap(Buffer& o) noexcept {
    std::swap(m_ptr, o.m_ptr);
    std::swap(m_cap, o.m_cap);
    std::swap(m_tally, o.m_tally);
  }

  void upload(const std::vector<T>& v) { reserve(v.size(), "upload"); Exec::from_host(m_ptr, v.data(), v.size() * sizeof(T)); }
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
};

}  // namespace sph
