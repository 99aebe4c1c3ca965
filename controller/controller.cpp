#include "controller/controller.hpp"

#include <vector>

#include "common/cvode_integrator.hpp"
#include "common/errors.hpp"
#include "plant/quarter_car.hpp"

namespace qcar {
namespace {

using RowVector4 = Eigen::Matrix<double, 1, 4>;


class PassiveController final : public Controller {
 public:
  ForceSample command(const SensorSample& x) override { return {x.step, x.time_ns, 0.0}; }
  DiscreteLinearSystem linear_model() const override { return memoryless(RowVector4::Zero()); }
};

class StateFeedbackController final : public Controller {
 public:
  explicit StateFeedbackController(const RowVector4& gain) : gain_(gain) {}
  ForceSample command(const SensorSample& x) override {
    return {x.step, x.time_ns, gain_ * Eigen::Map<const Vector4>(x.state.data())};
  }
  DiscreteLinearSystem linear_model() const override { return memoryless(gain_); }

 private:
  RowVector4 gain_;
};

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

class BacksteppingController final : public Controller {
 public:
  explicit BacksteppingController(const Scenario& s)
      : gain_(Eigen::Map<const RowVector4>(s.controller.gain.data())),
        a_(QuarterCarModel(s.vehicle).a()),
        b_(QuarterCarModel(s.vehicle).b()),
        step_s_(to_seconds(s.run.step_ns)),
        delay_steps_(static_cast<std::size_t>(s.controller.model_delay_ns / s.run.step_ns)),
        form_(s.controller.predictor),
        exact_(make_exact(a_, b_, step_s_, delay_steps_)),
        history_(delay_steps_),
        transition_(exact_.phi_to_d()) {  // e^{A D} as Phi^d, consistent with the kernel
    if (form_ == PredictorForm::kOde)
      integrator_ = std::make_unique<CvodeIntegrator>(
          a_, CvodeSettings{s.controller.rtol, s.controller.atol, 100000});
  }

  ForceSample command(const SensorSample& x) override {
    QCAR_DEMAND(x.step == next_step_);
    if (form_ == PredictorForm::kExact) z_ = exact_.value();
    last_z_ = z_;
    const double u = gain_ * (transition_ * Eigen::Map<const Vector4>(x.state.data()) + z_);
    if (form_ == PredictorForm::kExact) {
      exact_.push(u);
    } else {
      const double oldest = delay_steps_ > 0 ? history_.at(delay_steps_) : u;
      const Vector4 forcing = b_ * u - transition_ * b_ * oldest;
      const double t0 = static_cast<double>(x.step) * step_s_;
      integrator_->integrate(PredictorRightHandSide(a_, forcing), t0, t0 + step_s_, z_.data());
      history_.push(u);
    }
    ++next_step_;
    return {x.step, x.time_ns, u};
  }

  // State: [U_{k-1}, ..., U_{k-d}]; the ODE form is the same map (to tolerance).
  DiscreteLinearSystem linear_model() const override {
    // States: U_{k-1}, ..., U_{k-d} (a shift register); U_k = h c + j X.
    const Eigen::Index d = static_cast<Eigen::Index>(delay_steps_);
    const RowVector4 j = gain_ * transition_;
    Eigen::RowVectorXd h(d);
    for (Eigen::Index i = 0; i < d; ++i) h(i) = gain_ * exact_.kernel()[static_cast<std::size_t>(i)];
    DiscreteLinearSystem sys{SparseMatrix(d, d), SparseMatrix(d, 4), h.sparseView(0.0, 0.0), j.sparseView(0.0, 0.0)};
    if (d > 0) {
      std::vector<Eigen::Triplet<double>> f, g;
      for (Eigen::Index i = 0; i < d; ++i) f.emplace_back(0, i, h(i));
      for (Eigen::Index i = 1; i < d; ++i) f.emplace_back(i, i - 1, 1.0);
      for (Eigen::Index c = 0; c < 4; ++c) g.emplace_back(0, c, j(c));
      sys.f.setFromTriplets(f.begin(), f.end());
      sys.g.setFromTriplets(g.begin(), g.end());
    }
    return sys;
  }

  Vector4 predictor_state() const override { return last_z_; }

 private:
  static ExactPredictor make_exact(const Matrix4& a, const Vector4& b, double h, std::size_t d) {
    const ZeroOrderHold zoh = zero_order_hold(a, b, h);
    return ExactPredictor(zoh.phi, zoh.gamma, d);
  }

  RowVector4 gain_;
  Matrix4 a_;
  Vector4 b_;
  double step_s_;
  std::size_t delay_steps_;
  PredictorForm form_;
  ExactPredictor exact_;
  CommandHistory history_;  // the ODE form's U_{k-d}
  Matrix4 transition_;
  Vector4 z_ = Vector4::Zero();       // z at the next step to command
  Vector4 last_z_ = Vector4::Zero();  // z used by the last command
  std::unique_ptr<CvodeIntegrator> integrator_;
  std::int64_t next_step_ = 0;
};

}  // namespace

ExactPredictor::ExactPredictor(const Matrix4& phi, const Vector4& gamma, std::size_t delay_steps)
    : phi_(phi), gamma_(gamma), history_(delay_steps) {
  Matrix4 phi_power = Matrix4::Identity();
  for (std::size_t j = 1; j <= delay_steps; ++j) {
    kernel_.push_back(phi_power * gamma);  // Phi^{j-1} Gamma
    phi_power = phi_power * phi;
  }
  phi_to_d_ = phi_power;
  phi_to_d_gamma_ = phi_power * gamma;
}

void ExactPredictor::push(double u) {
  if (history_.capacity() == 0) return;  // d = 0: z stays zero
  z_ = phi_ * z_ + gamma_ * u - phi_to_d_gamma_ * history_.at(history_.capacity());
  history_.push(u);
}

Vector4 ExactPredictor::naive_sum() const {
  Vector4 sum = Vector4::Zero();
  for (std::size_t j = 1; j <= history_.capacity(); ++j) sum += kernel_[j - 1] * history_.at(j);
  return sum;
}

std::unique_ptr<Controller> make_controller(const Scenario& s) {
  switch (s.controller.type) {
    case ControllerType::kPassive: return std::make_unique<PassiveController>();
    case ControllerType::kSfc:
      return std::make_unique<StateFeedbackController>(Eigen::Map<const RowVector4>(s.controller.gain.data()));
    case ControllerType::kDbc: return std::make_unique<BacksteppingController>(s);
  }
  QCAR_DEMAND(false);
  return nullptr;
}

}  // namespace qcar
