// The model kinds' entry points, one table per kind: each lib/fit/kinds/*.cc instantiates the
// per-kind layer (kind_fit.h) for its kind and fills its table; OpsOf(kind) is the one place that
// goes from the run-time kind to them.
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "fit/estimator.h"

namespace crossid {
namespace fit_detail {
struct Solution;
}

/// A kind's fit (its translation unit lib/fit/kinds/NAME.cc).
struct KindOps {
  FitResult (*fit)(const std::vector<Experiment>&, const ModelStructure&, const FitOptions&);
  /// The model fixed, the experiment's offsets and initial state by least squares; the simulation.
  std::vector<double> (*simulate_with_nuisance)(const Experiment&, const ModelStructure&, const ProcessModel&,
                                                std::vector<double>* nuisance);
  /// The streaming problem's cost 0.5 r^T r, J^T J and J^T r at x = [p, delay, nu...].
  double (*linearize)(const std::vector<Experiment>&, const ModelStructure&, const Eigen::VectorXd& x,
                      Eigen::MatrixXd* H, Eigen::VectorXd* g);
};

/// A kind's reference path (lib/fit/kinds/NAME_reference.cc): the dense Ceres solver and the checks.
struct ReferenceOps {
  fit_detail::Solution (*solve_dense)(const std::vector<Experiment>&, const ModelStructure&,
                                      const FitOptions&, double tau_min, fit_detail::Solution start);
  bool (*check_jacobians)(const Experiment&, const ModelStructure&, const ProcessModel&, double delay,
                          std::vector<double> nuisance, double* error);
  bool (*check_normal_equations)(const Experiment&, const ModelStructure&, const ProcessModel&, double delay,
                                 std::vector<double> nuisance, double* error);
};

/// Kind K's tables, each defined in its own translation unit (lib/fit/kinds/).
template <ModelKind K>
const KindOps& OpsFor();
template <ModelKind K>
const ReferenceOps& ReferenceOpsFor();

/// The tables of the run-time kind k.
const KindOps& OpsOf(ModelKind k);
const ReferenceOps& ReferenceOpsOf(ModelKind k);

}  // namespace crossid
