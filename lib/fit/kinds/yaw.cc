// The output-error fit of the yaw torque model (YawTorque, eq. 3.23): the
// per-kind layer (fit/kind_fit.h) instantiated for this kind alone.
#include "fit/kind_fit.h"

namespace crossid {

template <>
const KindOps& OpsFor<ModelKind::kYaw>() {
  static const KindOps ops = fit_detail::MakeOps<ModelKind::kYaw>();
  return ops;
}

}  // namespace crossid
