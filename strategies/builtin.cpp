#include "strategies/builtin.h"

namespace sph {

void register_builtin_strategies(StrategyRegistry& r) {
  register_builtin_cpu(r);
#if defined(SPINDRIFT_HAVE_CUDA)
  register_builtin_cuda(r);
#endif
}

}  // namespace sph
