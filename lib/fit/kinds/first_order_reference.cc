// The dense reference solver and the checks of the first-order rate model (FirstOrderRate, eqs. 3.26-3.29):
// the reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kFirstOrder>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kFirstOrder>();
  return ops;
}

}  // namespace crossid
