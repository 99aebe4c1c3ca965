// ISO 2631-1 frequency weighting Wk (vertical whole-body vibration), the
// comfort measure vehicle engineers quote:
//   Wk(s) = Hh(s) Hl(s) Ht(s) Hs(s)
//   Hh = s^2 / (s^2 + w1 s/Q1 + w1^2)                 high-pass,  f1 = 0.4 Hz, Q1 = 1/sqrt(2)
//   Hl = w2^2 / (s^2 + w2 s/Q2 + w2^2)                 low-pass,   f2 = 100 Hz, Q2 = 1/sqrt(2)
//   Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)       transition, f3 = f4 = 12.5 Hz, Q4 = 0.63
//   Hs = (s^2 + w5 s/Q5 + w5^2) / (s^2 + w6 s/Q6 + w6^2)  upward step, f5 = 2.37, f6 = 3.35 Hz, Q5 = Q6 = 0.91
// The filter is discretised exactly for a signal held over each step.
#pragma once

#include <complex>

#include "common/linear.hpp"

namespace qcar {

// |Wk(j 2 pi f)|.
double wk_gain(double frequency_hz);

// Streams samples through the discretised Wk filter; rms() is the
// frequency-weighted RMS of everything pushed so far.
class WkWeightedRms {
 public:
  explicit WkWeightedRms(double step_s);
  void push(double acceleration);
  double rms() const;
  // Forgets the average so far, keeps the filter's state.
  void restart_average() {
    sum_sq_ = 0;
    count_ = 0;
  }

 private:
  Eigen::MatrixXd phi_;
  Eigen::VectorXd gamma_, state_;
  Eigen::RowVectorXd h_;
  double j_ = 0;
  double sum_sq_ = 0;
  long count_ = 0;
};

}  // namespace qcar
