#include "controller/delay_predictor.hpp"

#include "common/cvode_integrator.hpp"
#include "common/errors.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {
namespace {

// The paper's ODE for z over one step with U_k and U_{k-d} held.
class PredictorRightHandSide final : public OdeRightHandSide {
 public:
  PredictorRightHandSide(const Matrix4& a, const Vector4& forcing) : a_(a), forcing_(forcing) {}
  void derivatives(double, const double* z, double* dzdt) const override {
    Eigen::Map<Vector4> out(dzdt);
    out = a_ * Eigen::Map<const Vector4>(z) + forcing_;
  }

 private:
  const Matrix4& a_;
  Vector4 forcing_;
};

class ExactForm final : public DelayPredictor {
 public:
  explicit ExactForm(const DbcModel& m) : exact_(m.phi, m.gamma, m.delay_steps) {}
  Vector4 value() const override { return exact_.value(); }
  void advance(double u, std::int64_t, const CommandHistory& history) override {
    const std::size_t d = exact_.delay_steps();
    exact_.push(u, d > 0 ? history.at(d) : 0.0);
  }
  const ExactPredictor& exact() const override { return exact_; }

 private:
  ExactPredictor exact_;
};

class OdeForm final : public DelayPredictor {
 public:
  OdeForm(const ControllerConfig& c, const DbcModel& m)
      : a_(m.a),
        b_(m.b),
        step_s_(m.step_s),
        exact_(m.phi, m.gamma, m.delay_steps),
        integrator_(a_, CvodeSettings{c.rtol, c.atol, 100000}) {}
  Vector4 value() const override { return z_; }
  void advance(double u, std::int64_t step, const CommandHistory& history) override {
    const std::size_t d = exact_.delay_steps();
    const double oldest = d > 0 ? history.at(d) : u;
    const Vector4 forcing = b_ * u - exact_.phi_to_d() * b_ * oldest;
    const double t0 = static_cast<double>(step) * step_s_;
    integrator_.integrate(PredictorRightHandSide(a_, forcing), t0, t0 + step_s_, z_.data());
  }
  const ExactPredictor& exact() const override { return exact_; }

 private:
  Matrix4 a_;
  Vector4 b_;
  double step_s_;
  ExactPredictor exact_;  // e^{AD} as Phi^d, and the linear map
  CvodeIntegrator integrator_;
  Vector4 z_ = Vector4::Zero();
};

}  // namespace

DbcModel::DbcModel(const Scenario& s)
    : vehicle(s.vehicle),
      step_s(to_seconds(s.run.step_ns)),
      delay_steps(static_cast<std::size_t>(s.controller.model_delay_ns / s.run.step_ns)) {
  const QuarterCarModel model(s.vehicle);
  a = model.a();
  b = model.b();
  const ZeroOrderHold zoh = zero_order_hold(a, b, step_s);
  phi = zoh.phi;
  gamma = zoh.gamma;
}

ExactPredictor::ExactPredictor(const Matrix4& phi, const Vector4& gamma, std::size_t delay_steps)
    : phi_(phi), gamma_(gamma) {
  Matrix4 phi_power = Matrix4::Identity();
  for (std::size_t j = 1; j <= delay_steps; ++j) {
    kernel_.push_back(phi_power * gamma);  // Phi^{j-1} Gamma
    phi_power = phi_power * phi;
  }
  phi_to_d_ = phi_power;
  phi_to_d_gamma_ = phi_power * gamma;
}

void ExactPredictor::push(double u, double u_d_steps_before) {
  if (kernel_.empty()) return;  // d = 0: z stays zero
  z_ = phi_ * z_ + gamma_ * u - phi_to_d_gamma_ * u_d_steps_before;
}

Vector4 ExactPredictor::naive_sum(const CommandHistory& history) const {
  QCAR_DEMAND(history.capacity() >= kernel_.size());
  Vector4 sum = Vector4::Zero();
  for (std::size_t j = 1; j <= kernel_.size(); ++j) sum += kernel_[j - 1] * history.at(j);
  return sum;
}

std::unique_ptr<DelayPredictor> make_delay_predictor(const ControllerConfig& config, const DbcModel& model) {
  if (config.predictor == PredictorForm::kOde) return std::make_unique<OdeForm>(config, model);
  return std::make_unique<ExactForm>(model);
}

}  // namespace qcar
