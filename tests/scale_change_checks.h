// What a split or a merge must conserve, checked on the snapshot right after it: the
// particles created (split children; merged low-resolution particles) carry exactly the
// mass and, to rounding, the momentum of the particles they replace (parents; the eight
// high-resolution particles), and ids stay unique. Used by the tests of both blending
// schemes (test_adaptivity, test_blending), which must hold the same bounds.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <set>

#include "core/io/output.h"
#include "core/particles/fields.h"

namespace sph::test {

// Sums over the particles created by a scale change and over the ones it replaces.
struct ScaleChangeSums {
  int64_t created = 0, replaced = 0;
  double created_mass = 0, replaced_mass = 0;
  double created_mom[3] = {0, 0, 0}, replaced_mom[3] = {0, 0, 0};
};

// Split: children are the level-1 particles (all in insert state right after a split of
// a single-scale start), parents the particles in delete state.
// Merge: new particles are level 0 in insert state, the replaced ones level 1 in delete.
inline ScaleChangeSums scale_change_sums(const FrameSnapshot& f, bool merge) {
  ScaleChangeSums s;
  for (size_t i = 0; i < f.count(); ++i) {
    bool created = merge ? (f.level[i] == 0 && f.state[i] == kStateInsert) : f.level[i] == 1;
    bool replaced = merge ? (f.level[i] == 1 && f.state[i] == kStateDelete) : f.state[i] == kStateDelete;
    if (!created && !replaced) continue;
    (created ? s.created : s.replaced)++;
    (created ? s.created_mass : s.replaced_mass) += f.mass[i];
    for (int a = 0; a < 3; ++a)
      (created ? s.created_mom : s.replaced_mom)[a] += double(f.mass[i]) * f.velocity[3 * i + a];
  }
  return s;
}

inline void expect_unique_ids(const FrameSnapshot& f) {
  std::set<int64_t> ids(f.id.begin(), f.id.end());
  EXPECT_EQ(ids.size(), f.count()) << "ids are not unique";
}

// Eight children per parent with exactly the parent's mass (m_H = m_L / 8 is exact in
// binary) and its momentum to rounding. Returns the number of parents.
inline int64_t expect_split_conserves(const FrameSnapshot& f) {
  ScaleChangeSums s = scale_change_sums(f, false);
  EXPECT_GT(s.replaced, 0) << "nothing was split";
  EXPECT_EQ(s.created, 8 * s.replaced) << "eight children per parent";
  EXPECT_EQ(s.created_mass, s.replaced_mass);
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(s.created_mom[a], s.replaced_mom[a], 1e-9 + 1e-6 * std::fabs(s.replaced_mom[a])) << "axis " << a;
  expect_unique_ids(f);
  return s.replaced;
}

// One new low-resolution particle per merge, with the mass of the eight it replaces and
// their momentum to rounding (the new mass is a float sum of eight, hence 1e-6).
inline void expect_merge_conserves(const FrameSnapshot& f, int64_t merges) {
  ScaleChangeSums s = scale_change_sums(f, true);
  EXPECT_EQ(s.created, merges);
  EXPECT_NEAR(s.created_mass, s.replaced_mass, 1e-6 * s.replaced_mass);
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(s.created_mom[a], s.replaced_mom[a], 1e-7 + 1e-5 * std::fabs(s.replaced_mom[a])) << "axis " << a;
  expect_unique_ids(f);
}

}  // namespace sph::test
