// The output-error fit of the hover attitude model with tied poles (GyroHover as GyroHoverTied, Table 3.7):
// the per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kSecondOrderTied>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kSecondOrderTied>();
  return ops;
}

}  // namespace crossid
