// Bit-for-bit comparison of float arrays (a state the same "bit for bit"): memcmp, so a
// NaN equals the same NaN and 0 differs from -0, unlike ==.
#pragma once
#include <cstring>
#include <vector>

inline bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}
