// The output-error fit of the first-order rate model (FirstOrderRate, eqs. 3.26-3.29): the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kFirstOrder>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kFirstOrder>();
  return ops;
}

}  // namespace crossid
