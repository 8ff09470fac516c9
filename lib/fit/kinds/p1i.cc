// The output-error fit of the process model P1I: the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kP1I>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kP1I>();
  return ops;
}

}  // namespace crossid
