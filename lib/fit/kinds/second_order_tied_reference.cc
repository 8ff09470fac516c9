// The dense reference solver and the checks of the hover attitude model with tied poles (GyroHover as
// GyroHoverTied, Table 3.7): the reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kSecondOrderTied>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kSecondOrderTied>();
  return ops;
}

}  // namespace crossid
