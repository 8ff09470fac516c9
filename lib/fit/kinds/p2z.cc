// The output-error fit of the process model P2Z: the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kP2Z>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kP2Z>();
  return ops;
}

}  // namespace crossid
