// The output-error fit of the process model P2I: the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kP2I>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kP2I>();
  return ops;
}

}  // namespace crossid
