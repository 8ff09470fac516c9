// The dense reference solver and the checks of the process model P2: the
// reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kP2>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kP2>();
  return ops;
}

}  // namespace crossid
