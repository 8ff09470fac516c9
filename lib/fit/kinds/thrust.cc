// The output-error fit of the rotor thrust model (RotorThrust, eqs. 3.19, 3.22): the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kThrust>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kThrust>();
  return ops;
}

}  // namespace crossid
