// The output-error fit of the process model P1: the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kP1>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kP1>();
  return ops;
}

}  // namespace crossid
