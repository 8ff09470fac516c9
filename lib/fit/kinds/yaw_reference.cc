// The dense reference solver and the checks of the yaw torque model (YawTorque, eq. 3.23): the
// reference layer (fit/kind_reference.h) instantiated for this kind alone.
#include "fit/kind_reference.h"

namespace crossid {

template <>
const ReferenceOps& ReferenceOpsFor<ModelKind::kYaw>() {
  static const ReferenceOps ops = fit_detail::MakeReferenceOps<ModelKind::kYaw>();
  return ops;
}

}  // namespace crossid
