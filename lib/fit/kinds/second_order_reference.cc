// The dense reference solver and the checks of the hover attitude model (GyroHover, eqs. 3.24, 3.25): the
// reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kSecondOrder>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kSecondOrder>();
  return ops;
}

}  // namespace crossid
