// A grow-only typed array in the memory space of an execution backend. Allocation
// happens at setup (capacity); a steady-state step never allocates.
#pragma once
#include <cstddef>
#include <utility>
#include <vector>

namespace sph {

template <class T, class Exec>
class Buffer {
 public:
  Buffer() = default;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept { swap(o); }
  Buffer& operator=(Buffer&& o) noexcept { swap(o); return *this; }
  ~Buffer() { Exec::free(m_ptr); }

  // Grows to at least n elements (contents are not preserved on growth).
  void reserve(size_t n, const char* what) {
    if (n <= m_cap) return;
    Exec::free(m_ptr);
    m_ptr = static_cast<T*>(Exec::alloc(n * sizeof(T), what));
    m_cap = n;
  }
  T* data() { return m_ptr; }
  const T* data() const { return m_ptr; }
  size_t capacity() const { return m_cap; }
  void swap(Buffer& o) noexcept { std::swap(m_ptr, o.m_ptr); std::swap(m_cap, o.m_cap); }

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
};

}  // namespace sph
