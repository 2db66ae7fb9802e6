#include "clutch_hil/controller/driveline_observer.hpp"

#include <cmath>

namespace clutch_hil::controller {

namespace {
constexpr int kN = DrivelineObserverState::kN;
using Vec = Eigen::Matrix<double, kN, 1>;
using Mat = Eigen::Matrix<double, kN, kN>;
using S = DrivelineObserverState;

double j_eq(const DrivelineCalibration& c) {
  return c.output_inertia_kgm2 + c.ratio_1 * c.ratio_1 * c.turbine_inertia_kgm2;
}

// dx/dt of the model (header), with the inputs held over the step.
Vec derivative(const Vec& x, const DrivelineObserverInputs& in, const DrivelineCalibration& c,
               const DrivelineObserverParams& p) {
  const double w_t = c.ratio_1 * x(S::kWo);
  const double rel = x(S::kWo) - c.final_drive * x(S::kWw);
  const double t_shaft = c.shaft_stiffness_nmprad * x(S::kTheta) + c.shaft_damping_nmsprad * rel;
  Vec f = Vec::Zero();
  f(S::kWe) = (in.engine_torque_nm - x(S::kBe) - pump_torque_nm(c, x(S::kWe), w_t)) / c.engine_inertia_kgm2;
  f(S::kWo) = (c.ratio_1 * turbine_torque_nm(c, x(S::kWe), w_t) - (c.ratio_1 - c.ratio_2) * x(S::kTc) - t_shaft) / j_eq(c);
  f(S::kTheta) = rel;
  f(S::kTc) = x(S::kTcRate);
  f(S::kObs) = (c.shaft_stiffness_nmprad * x(S::kTheta) - x(S::kObs)) / p.observer_tau_s;
  f(S::kWw) = (c.final_drive * t_shaft - x(S::kRoad)) / c.vehicle_inertia_kgm2;
  return f;
}

// Jacobian of derivative(): the converter maps by central differences, the rest exact.
Mat jacobian(const Vec& x, const DrivelineCalibration& c, const DrivelineObserverParams& p) {
  const double w_e = x(S::kWe), w_t = c.ratio_1 * x(S::kWo), h = 1e-3;
  const double tp_e = (pump_torque_nm(c, w_e + h, w_t) - pump_torque_nm(c, w_e - h, w_t)) / (2 * h);
  const double tp_t = (pump_torque_nm(c, w_e, w_t + h) - pump_torque_nm(c, w_e, w_t - h)) / (2 * h);
  const double tt_e = (turbine_torque_nm(c, w_e + h, w_t) - turbine_torque_nm(c, w_e - h, w_t)) / (2 * h);
  const double tt_t = (turbine_torque_nm(c, w_e, w_t + h) - turbine_torque_nm(c, w_e, w_t - h)) / (2 * h);
  const double je = c.engine_inertia_kgm2, jq = j_eq(c), jv = c.vehicle_inertia_kgm2, r1 = c.ratio_1;
  const double k = c.shaft_stiffness_nmprad, d = c.shaft_damping_nmsprad, fd = c.final_drive;
  Mat a = Mat::Zero();
  a(S::kWe, S::kWe) = -tp_e / je;
  a(S::kWe, S::kWo) = -tp_t * r1 / je;
  a(S::kWe, S::kBe) = -1.0 / je;
  a(S::kWo, S::kWe) = r1 * tt_e / jq;
  a(S::kWo, S::kWo) = (r1 * r1 * tt_t - d) / jq;
  a(S::kWo, S::kWw) = d * fd / jq;
  a(S::kWo, S::kTheta) = -k / jq;
  a(S::kWo, S::kTc) = -(r1 - c.ratio_2) / jq;
  a(S::kTheta, S::kWo) = 1.0;
  a(S::kTheta, S::kWw) = -fd;
  a(S::kTc, S::kTcRate) = 1.0;
  a(S::kObs, S::kTheta) = k / p.observer_tau_s;
  a(S::kObs, S::kObs) = -1.0 / p.observer_tau_s;
  a(S::kWw, S::kTheta) = fd * k / jv;
  a(S::kWw, S::kWo) = fd * d / jv;
  a(S::kWw, S::kWw) = -fd * fd * d / jv;
  a(S::kWw, S::kRoad) = -1.0 / jv;
  return a;
}

constexpr int kM = DrivelineObserverState::kMeas;
using MeasVec = Eigen::Matrix<double, kM, 1>;
using MeasMat = Eigen::Matrix<double, kM, kN>;

// The measurements: engine, output, turbine and wheel speeds, and the observer's torque.
void measurement_model(const DrivelineObserverInputs& in, const DrivelineCalibration& c, const DrivelineObserverParams& p,
                       MeasMat& h, MeasVec& y, MeasVec& r) {
  h.setZero();
  h(0, S::kWe) = 1.0;
  h(1, S::kWo) = 1.0;
  h(2, S::kWo) = c.ratio_1;
  h(3, S::kObs) = 1.0;
  h(3, S::kBo) = 1.0;
  h(4, S::kWw) = 1.0;
  y << in.engine_radps, in.output_radps, in.turbine_radps, in.observer_torque_nm, in.wheel_radps;
  r << p.engine_speed_sigma_radps, p.output_speed_sigma_radps, p.turbine_speed_sigma_radps, p.observer_sigma_nm,
      p.wheel_speed_sigma_radps;
  r = r.cwiseAbs2();
}

void clear_clutch(Vec& x, Mat& P) {
  for (int i : {static_cast<int>(S::kTc), static_cast<int>(S::kTcRate)}) {
    x(i) = 0;
    P.row(i).setZero();
    P.col(i).setZero();
  }
}
}  // namespace

double driveline_turbine_torque_nm(const DrivelineObserverState& s, const DrivelineCalibration& c) {
  return turbine_torque_nm(c, s.x(S::kWe), c.ratio_1 * s.x(S::kWo));
}

double DrivelineObserverState::clutch_torque_sigma_nm() const { return std::sqrt(std::max(0.0, P(kTc, kTc))); }

DrivelineObserverState driveline_observer_init(const DrivelineObserverInputs& in, const DrivelineCalibration& c,
                                               const DrivelineObserverParams& p) {
  DrivelineObserverState s;
  s.x(S::kWe) = in.engine_radps;
  s.x(S::kWo) = in.output_radps;
  s.x(S::kTheta) = in.observer_torque_nm / c.shaft_stiffness_nmprad;
  s.x(S::kObs) = in.observer_torque_nm;
  s.x(S::kWw) = in.wheel_radps;
  // The road load as if the car did not accelerate: wrong by J_v a_w, which the wheel
  // speed's slope corrects within the first tenths of a second.
  s.x(S::kRoad) = c.final_drive * in.observer_torque_nm;
  Vec sd = Vec::Zero();
  sd(S::kWe) = p.engine_speed_sigma_radps;
  sd(S::kWo) = p.output_speed_sigma_radps;
  sd(S::kTheta) = 10.0 / c.shaft_stiffness_nmprad;
  sd(S::kBe) = 10.0;
  sd(S::kObs) = p.observer_sigma_nm;
  sd(S::kBo) = p.observer_offset_sigma_nm;
  sd(S::kWw) = p.wheel_speed_sigma_radps;
  sd(S::kRoad) = c.final_drive * std::max(100.0, std::abs(in.observer_torque_nm));
  s.P = sd.cwiseAbs2().asDiagonal();
  s.initialised = true;
  return s;
}

DrivelineObserverState driveline_observer_step(const DrivelineObserverState& s0, const DrivelineObserverInputs& in,
                                               bool clutch_free, double dt, const DrivelineCalibration& c,
                                               const DrivelineObserverParams& p) {
  DrivelineObserverState s = s0;
  // Predict: Heun on the state, a second-order series of exp(A dt) on the covariance.
  const Vec f0 = derivative(s.x, in, c, p);
  const Vec f1 = derivative(s.x + dt * f0, in, c, p);
  s.x += 0.5 * dt * (f0 + f1);
  const Mat ad = jacobian(s.x, c, p) * dt;
  const Mat phi = Mat::Identity() + ad + 0.5 * ad * ad;
  Mat q = Mat::Zero();
  const double qj = p.clutch_jerk_psd;
  q(S::kTc, S::kTc) = qj * dt * dt * dt / 3;
  q(S::kTc, S::kTcRate) = q(S::kTcRate, S::kTc) = qj * dt * dt / 2;
  q(S::kTcRate, S::kTcRate) = qj * dt;
  const double we_noise = dt * p.engine_torque_sigma_nm / c.engine_inertia_kgm2;
  q(S::kWe, S::kWe) = we_noise * we_noise;
  q(S::kRoad, S::kRoad) = p.road_load_walk_nmps * p.road_load_walk_nmps * dt;
  q(S::kBe, S::kBe) = p.engine_bias_walk_nmps * p.engine_bias_walk_nmps * dt;
  q(S::kBo, S::kBo) = p.observer_offset_walk_nmps * p.observer_offset_walk_nmps * dt;
  s.P = phi * s.P * phi.transpose() + q;
  if (clutch_free) clear_clutch(s.x, s.P);  // the gain then leaves the clutch's torque at zero
  // Update with all five measurements at once (their noises are independent).
  MeasMat h;
  MeasVec y, r;
  measurement_model(in, c, p, h, y, r);
  const Eigen::Matrix<double, kM, kM> sm = h * s.P * h.transpose() + Eigen::Matrix<double, kM, kM>(r.asDiagonal());
  const Eigen::LDLT<Eigen::Matrix<double, kM, kM>> ldlt(sm);
  const Eigen::Matrix<double, kN, kM> k = ldlt.solve(h * s.P).transpose();
  s.innovation = y - h * s.x;
  s.innovation_cov = sm;
  s.transition = phi;
  s.gain = k;
  s.x += k * s.innovation;
  // Joseph form: keeps P symmetric and positive.
  const Mat ikh = Mat::Identity() - k * h;
  s.P = ikh * s.P * ikh.transpose() + k * r.asDiagonal() * k.transpose();
  if (clutch_free) clear_clutch(s.x, s.P);
  s.P = 0.5 * (s.P + s.P.transpose());
  return s;
}

Eigen::Matrix<double, DrivelineObserverState::kMeas, DrivelineObserverState::kN> driveline_measurement_matrix(
    const DrivelineCalibration& c) {
  MeasMat h;
  MeasVec y, r;
  measurement_model(DrivelineObserverInputs{}, c, DrivelineObserverParams{}, h, y, r);
  return h;
}

}  // namespace clutch_hil::controller
