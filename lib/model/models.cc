#include "model/models.h"

#include <algorithm>
#include <stdexcept>

namespace crossid {
namespace {

template <typename M>
constexpr bool kHasDelay = requires(M m) {
  M::kDelayName;
};

ProcessModel GainWithDelay(double K, double delay) {
  ProcessP0<> p;
  p.K = K;
  p.Td = delay;
  return p;
}

}  // namespace

std::vector<ParameterInfo> DeclaredParameters(const ProcessModel& model) {
  return std::visit(
      [](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        std::vector<ParameterInfo> declared(M::kParameters.begin(), M::kParameters.end());
        if constexpr (kHasDelay<M>) declared.push_back({M::kDelayName, "s", ParameterRole::kDelay});
        return declared;
      },
      model);
}

std::vector<std::string> ParameterNames(const ProcessModel& model) {
  std::vector<std::string> names;
  for (const ParameterInfo& p : DeclaredParameters(model)) names.emplace_back(p.name);
  return names;
}

std::vector<double> ParameterValues(const ProcessModel& model) {
  return std::visit(
      [](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        std::vector<double> v(M::kShape);
        m.Pack(v.data());
        if constexpr (kHasDelay<M>) v.push_back(DelayOf(m));
        return v;
      },
      model);
}

ProcessModel WithParameterValues(const ProcessModel& like, const std::vector<double>& values) {
  return std::visit(
      [&](const auto& m) -> ProcessModel {
        using M = std::decay_t<decltype(m)>;
        constexpr std::size_t n = M::kShape + (kHasDelay<M> ? 1 : 0);
        if (values.size() != n) throw std::invalid_argument("WithParameterValues: wrong number of values");
        M out = M::Unpack(values.data(), kHasDelay<M> ? values.back() : 0.0);
        if constexpr (requires { out.known; }) out.known = m.known;
        return out;
      },
      like);
}

double DelayOf(const ProcessModel& model) {
  return std::visit([](const auto& m) { return DelayOf(m); }, model);
}

double TimeScale(const ProcessModel& model) {
  return std::visit(
      [](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        if constexpr (requires { m.known; }) {
          return std::max(1.0, m.known.tau_f);  // yaw: its rate integrates the torque
        } else {
          std::vector<double> v(M::kShape);
          m.Pack(v.data());
          double top = 0;  // 0 for a pure gain: the residual tests take two samples
          for (int i : TimeConstantsOf<M>()) top = std::max(top, v[static_cast<std::size_t>(i)]);
          if constexpr (requires { M::kStructure; }) {
            if constexpr (M::kStructure == ProcessStructure::kP2U)
              top = std::max(top, m.Tw / std::max(m.Zeta, 0.1));
          }
          if constexpr (requires { M::kIntegrates; }) {
            if (M::kIntegrates) top = std::max(1.0, top);
          }
          return top;
        }
      },
      model);
}

std::optional<ProcessStructure> ParseProcessStructure(std::string_view name, bool* delay) {
  *delay = false;
  if (name.size() < 2 || (name[0] != 'P' && name[0] != 'p')) return std::nullopt;
  const char poles = name[1];
  bool i = false, z = false, u = false, d = false;
  for (char c : name.substr(2)) {
    bool* flag = nullptr;
    switch (c) {
      case 'D':
      case 'd':
        flag = &d;
        break;
      case 'I':
      case 'i':
        flag = &i;
        break;
      case 'Z':
      case 'z':
        flag = &z;
        break;
      case 'U':
      case 'u':
        flag = &u;
        break;
      default:
        return std::nullopt;
    }
    if (*flag) return std::nullopt;  // a letter twice
    *flag = true;
  }
  *delay = d;
  if (poles == '0' && !z && !u) return i ? ProcessStructure::kP0I : ProcessStructure::kP0;
  if (poles == '1' && !z && !u) return i ? ProcessStructure::kP1I : ProcessStructure::kP1;
  if (poles == '2' && !u) {
    if (i && z) return std::nullopt;
    return i ? ProcessStructure::kP2I : z ? ProcessStructure::kP2Z : ProcessStructure::kP2;
  }
  if (poles == '2' && u && !i && !z) return ProcessStructure::kP2U;
  if (poles == '3' && !i && !z && !u) return ProcessStructure::kP3;
  return std::nullopt;
}

const char* ProcessStructureSyntax() {
  return "P0, P1, P2 or P3 with D (delay) and one of I (integrator; P0, P1, P2), Z (zero; P2) or U "
         "(underdamped; "
         "P2)";
}

ProcessModel Reduced(const ProcessModel& model) {
  return std::visit(
      [&](const auto& m) -> ProcessModel {
        using M = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<M, FirstOrderRate<>>) {
          if (m.tau == 0) return GainWithDelay(m.K, m.delay);
        } else if constexpr (std::is_same_v<M, ProcessP1<>>) {
          if (m.Tp1 == 0) return GainWithDelay(m.K, m.Td);
        }
        return model;
      },
      model);
}

bool IsReduced(const ProcessModel& m) { return Reduced(m).index() != m.index(); }

std::complex<double> FrequencyResponse(const ProcessModel& model, double w) {
  return std::visit([w](const auto& m) { return FrequencyResponse(m, w); }, Reduced(model));
}

std::complex<double> DiscreteFrequencyResponse(const ProcessModel& model, double w, double h, bool zoh) {
  return std::visit([&](const auto& m) { return DiscreteFrequencyResponse(m, w, h, zoh); }, Reduced(model));
}

std::vector<std::complex<double>> DiscreteFrequencyResponses(const ProcessModel& model,
                                                             std::span<const double> w, double h, bool zoh) {
  return std::visit([&](const auto& m) { return DiscreteFrequencyResponses(m, w, h, zoh); }, Reduced(model));
}

}  // namespace crossid
