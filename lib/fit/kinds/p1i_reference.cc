// The dense reference solver and the checks of the process model P1I: the
// reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kP1I>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kP1I>();
  return ops;
}

}  // namespace crossid
