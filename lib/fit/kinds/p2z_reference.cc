// The dense reference solver and the checks of the process model P2Z: the
// reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kP2Z>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kP2Z>();
  return ops;
}

}  // namespace crossid
