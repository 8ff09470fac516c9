// The output-error fit of the hover attitude model (GyroHover, eqs. 3.24, 3.25): the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kSecondOrder>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kSecondOrder>();
  return ops;
}

}  // namespace crossid
