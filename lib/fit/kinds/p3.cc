// The output-error fit of the process model P3: the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kP3>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kP3>();
  return ops;
}

}  // namespace crossid
