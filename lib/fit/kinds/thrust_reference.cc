// The dense reference solver and the checks of the rotor thrust model (RotorThrust, eqs. 3.19, 3.22): the
// reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kThrust>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kThrust>();
  return ops;
}

}  // namespace crossid
