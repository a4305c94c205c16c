// Butterworth low-pass filters and filtered differentiation (paper §5.1).
// Mirrors flypar/control/filters.py (LowPass, FilteredDerivative); the sections come from
// flypar.control.filters.butterworth_sections.
#pragma once

#include <Eigen/Core>

namespace flypar {

// flypar.control.filters.LowPass on N channels: direct form II transposed, sections [b0 b1 b2 a1 a2].
template <int N>
class LowPass {
 public:
  using Signal = Eigen::Matrix<double, N, 1>;
  LowPass() = default;
  explicit LowPass(const Eigen::MatrixXd& sections)
      : sections_(sections), state_(2 * sections.rows(), N) {
    state_.setZero();
  }
  // The steady state of the constant input x (LowPass.reset).
  void reset(const Signal& x) {
    for (int i = 0; i < sections_.rows(); ++i) {
      const auto s = sections_.row(i);
      state_.row(2 * i + 1) = ((s[2] - s[4]) * x).transpose();
      state_.row(2 * i) = ((s[1] - s[3]) * x).transpose() + state_.row(2 * i + 1);
    }
  }
  Signal operator()(const Signal& x) {
    Signal y = x;
    for (int i = 0; i < sections_.rows(); ++i) {
      const auto s = sections_.row(i);
      const Signal out = s[0] * y + state_.row(2 * i).transpose();
      state_.row(2 * i) = (s[1] * y - s[3] * out).transpose() + state_.row(2 * i + 1);
      state_.row(2 * i + 1) = (s[2] * y - s[4] * out).transpose();
      y = out;
    }
    return y;
  }

 private:
  Eigen::MatrixXd sections_;
  Eigen::MatrixXd state_;  // rows 2i, 2i+1: the two states of section i
};

// flypar.control.filters.FilteredDerivative with second=True: backward differences, each low-passed.
template <int N>
class FilteredDerivative {
 public:
  using Signal = Eigen::Matrix<double, N, 1>;
  FilteredDerivative() = default;
  FilteredDerivative(const Eigen::MatrixXd& sections, double dt)
      : dt_(dt), first_(sections), second_(sections) {}
  void reset(const Signal& value) {
    previous_ = value;
    first_.reset(Signal::Zero());
    previous_rate_.setZero();
    second_.reset(Signal::Zero());
  }
  // (first, second derivative) after sample x.
  void operator()(const Signal& x, Signal& rate, Signal& acceleration) {
    rate = first_((x - previous_) / dt_);
    previous_ = x;
    acceleration = second_((rate - previous_rate_) / dt_);
    previous_rate_ = rate;
  }

 private:
  double dt_ = 1e-3;
  LowPass<N> first_, second_;
  Signal previous_ = Signal::Zero(), previous_rate_ = Signal::Zero();
};

}  // namespace flypar
