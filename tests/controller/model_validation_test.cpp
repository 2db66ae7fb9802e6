// Model validation as the thesis's Table 2.1: the low-order model's K1/K2 (fill and
// drain), Region-1 time and Region-4 delay/lag are fitted on the nominal plant only
// (training: baseline shifts at 10, 15, 20, 25, 30, 60 % pedal, and three calibration
// fills, pressure steps held then released, as on a test rig: baseline shifts alone barely
// fill at high pressure drop and never drain, so they cannot identify those flows), then
// the pressure RMSE excluding Region 1 is reported on those and on the off-nominal
// profiles at 25 % (testing), beside the system-identification model (2.1)-(2.3) fitted on
// the same baseline shifts. Thesis: 0.82 psi
// (10 %), 2.32 psi (60 %), 3.60 psi (25 %, over-boost + under-stroke); we must do at least
// as well. Fitting uses NLopt (Nelder-Mead on the logarithms of the coefficients).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <nlopt.hpp>

#include "clutch_hil/controller/estimator.hpp"
#include "clutch_hil/plant/sim.hpp"
#include "clutch_hil/plant/thesis_profiles.hpp"
#include "sysid_model.hpp"

using namespace clutch_hil;
using controller::ClutchModelParams;

namespace {
constexpr double kPsi = 6894.757293168;

struct Recording {
  std::string name;
  std::vector<double> cmd_pa, truth_pa;
  std::vector<int> truth_region;
};

// One shift of the real plant under an open-loop profile; the command held for a control
// period (2 ms) as the controller would send it; truth sampled at the same instants.
Recording record(const plant::Profile& prof, double pedal, const std::string& name, double timeout_s = 6.0) {
  plant::PlantParams p;
  p.sequence.repetitions = 1;
  p.sequence.pedal = pedal;
  p.sequence.settle_s = 0.3;
  p.sequence.shift_timeout_s = timeout_s;
  plant::PlantSim sim(p, 1);
  Recording r;
  r.name = name;
  double cmd = 0;
  while (!sim.done()) {
    const bool driving = sim.phase() == plant::SequencePhase::kDriving || sim.phase() == plant::SequencePhase::kSettling;
    if (sim.tick() % 2 == 0) {
      cmd = driving ? prof.at(sim.time_s() - sim.current_shift().start_s).onc_pa : 0.0;
      if (driving) {
        r.cmd_pa.push_back(cmd);
        r.truth_pa.push_back(sim.truth().onc.chamber_pa);
        r.truth_region.push_back(sim.truth().onc.region);
      }
    }
    sim.set_command(driving ? cmd : 0.0, driving ? prof.at(sim.time_s() - sim.current_shift().start_s).ofg_pa : 1.6e6);
    sim.step();
  }
  return r;
}

Recording record(plant::ThesisProfile kind, double pedal) {
  return record(plant::make_thesis_profile(kind, pedal), pedal,
                plant::profile_name(kind) + " " + std::to_string(static_cast<int>(std::lround(pedal * 100))) + " %");
}

// A calibration fill on the nominal plant, as on a hydraulic test rig: a pressure step held
// until the clutch is applied, then released, with the off-going clutch held. It excites
// what baseline shifts barely do: filling at a high pressure drop, and draining.
Recording calibration_fill(double step_pa) {
  const plant::Profile prof({{0.0, step_pa, 1.6e6}, {0.6, step_pa, 1.6e6}, {0.601, 0.0, 1.6e6}, {1.5, 0.0, 1.6e6}});
  return record(prof, 0.10, "calibration fill " + std::to_string(static_cast<int>(step_pa / 1e3)) + " kPa", 1.5);
}

double rmse_psi(const Recording& r, const ClutchModelParams& m) {
  controller::EstimatorState s = controller::initial_estimator_state(m, 0);
  double se = 0;
  int n = 0;
  for (size_t i = 0; i < r.cmd_pa.size(); ++i) {
    s = controller::estimator_step(s, r.cmd_pa[i], 80.0, 0.002, m);
    if (r.truth_region[i] < 2) continue;  // excluding Region 1, as the thesis
    const double d = s.p_pa - r.truth_pa[i];
    se += d * d;
    ++n;
  }
  return n ? std::sqrt(se / n) / kPsi : 1e9;
}

// Fitted: K1, K2 for filling and for draining (the thesis's two pairs), the Region-1
// time, and the Region-4 delay and lag (2.11).
double sysid_rmse_psi(const Recording& r, const sysid::SysIdParams& p) {
  const std::vector<double> y = sysid::response(r.cmd_pa, 0.002, p);
  double se = 0;
  int n = 0;
  for (size_t i = 0; i < y.size(); ++i) {
    if (r.truth_region[i] < 2) continue;
    const double d = y[i] - r.truth_pa[i];
    se += d * d;
    ++n;
  }
  return n ? std::sqrt(se / n) / kPsi : 1e9;
}

sysid::SysIdParams sysid_with(const std::vector<double>& x) {
  sysid::SysIdParams p;
  p.kp1 = x[0];
  p.tp1 = x[1];
  p.tp2 = x[2];
  p.td1 = x[3];
  p.kp2 = x[4];
  p.tp3 = x[5];
  p.td2 = x[6];
  p.kp3 = x[7];
  p.tp4 = x[8];
  p.t23_s = x[9];
  p.t34_s = x[10];
  return p;
}

ClutchModelParams with(const std::vector<double>& x) {
  ClutchModelParams m;
  m.k1_fill = std::exp(x[0]);
  m.k2_fill = std::exp(x[1]);
  m.k1_drain = std::exp(x[2]);
  m.k2_drain = std::exp(x[3]);
  m.region1_s = x[4];
  m.delay_s = x[5];
  m.region4_tau_s = x[6];
  return m;
}
}  // namespace

TEST(ModelValidation, FittedOnNominalShiftsMatchesTheThesisOrBetter) {
  std::vector<Recording> train;
  for (double pedal : {0.10, 0.15, 0.20, 0.25, 0.30, 0.60}) train.push_back(record(plant::ThesisProfile::kBaseline, pedal));
  for (double step : {250e3, 400e3, 600e3}) train.push_back(calibration_fill(step));
  std::vector<Recording> test;
  for (auto k : plant::all_thesis_profiles())
    if (k != plant::ThesisProfile::kBaseline) test.push_back(record(k, 0.25));

  // The fit starts from a rough hand calibration (not the controller's defaults, which
  // are the result of this fit), so the figures do not depend on them.
  ClutchModelParams initial;
  initial.k1_fill = 1e-10;
  initial.k2_fill = 1e-7;
  initial.k1_drain = 4e-11;
  initial.k2_drain = 3e-8;
  initial.region1_s = 0.040;
  initial.delay_s = 0.005;
  initial.region4_tau_s = 0.010;
  std::vector<double> x{std::log(initial.k1_fill), std::log(initial.k2_fill), std::log(initial.k1_drain),
                        std::log(initial.k2_drain), initial.region1_s, initial.delay_s, initial.region4_tau_s};
  nlopt::opt opt(nlopt::LN_NELDERMEAD, 7);
  opt.set_lower_bounds({std::log(1e-12), std::log(1e-9), std::log(1e-13), std::log(1e-10), 0.0, 0.0, 0.001});
  opt.set_upper_bounds({std::log(1e-8), std::log(1e-5), std::log(1e-8), std::log(1e-5), 0.2, 0.03, 0.05});
  opt.set_initial_step({0.5, 0.5, 0.5, 0.5, 0.01, 0.002, 0.003});
  opt.set_xtol_rel(1e-4);
  opt.set_maxeval(1500);
  struct Ctx {
    const std::vector<Recording>* runs;
  } ctx{&train};
  opt.set_min_objective(
      [](const std::vector<double>& v, std::vector<double>&, void* data) {
        const auto* c = static_cast<Ctx*>(data);
        double sum = 0;
        for (const auto& r : *c->runs) sum += std::pow(rmse_psi(r, with(v)), 2);
        return sum / static_cast<double>(c->runs->size());
      },
      &ctx);
  double best = 0;
  opt.optimize(x, best);
  const ClutchModelParams fitted = with(x);
  std::printf("fitted: K1 fill %.3g m3/(s Pa), K2 fill %.3g m3/(s Pa^0.5), K1 drain %.3g, K2 drain %.3g, Region 1 %.1f ms, "
              "T_d %.1f ms, T_p %.1f ms\n", fitted.k1_fill, fitted.k2_fill, fitted.k1_drain, fitted.k2_drain,
              fitted.region1_s * 1e3, fitted.delay_s * 1e3, fitted.region4_tau_s * 1e3);
  // The system-identification model of section 2.3, fitted on the baseline shifts of the
  // training data (its fixed switching times cannot follow the calibration fills, and
  // letting them pull the fit would be unfair to it).
  const std::vector<Recording> train_shifts(train.begin(), train.begin() + 6);
  Ctx sctx{&train_shifts};
  std::vector<double> xs{0.2, 0.02, 5.0, 0.03, 0.5, 0.02, 0.005, 1.0, 0.01, 0.15, 0.38};
  nlopt::opt sopt(nlopt::LN_NELDERMEAD, 11);
  sopt.set_lower_bounds({0.0, 0.001, 0.05, 0.0, 0.0, 0.001, 0.0, 0.2, 0.001, 0.02, 0.05});
  sopt.set_upper_bounds({2.0, 0.5, 1000.0, 0.1, 50.0, 0.5, 0.05, 2.0, 0.2, 0.6, 1.0});
  sopt.set_initial_step({0.1, 0.01, 2.0, 0.01, 0.3, 0.01, 0.002, 0.1, 0.005, 0.02, 0.03});
  sopt.set_xtol_rel(1e-4);
  sopt.set_maxeval(4000);
  sopt.set_min_objective(
      [](const std::vector<double>& v, std::vector<double>&, void* data) {
        const auto* c = static_cast<Ctx*>(data);
        double sum = 0;
        for (const auto& r : *c->runs) sum += std::pow(sysid_rmse_psi(r, sysid_with(v)), 2);
        return sum / static_cast<double>(c->runs->size());
      },
      &sctx);
  double sbest = 0;
  sopt.optimize(xs, sbest);
  const sysid::SysIdParams sysid = sysid_with(xs);

  std::printf("%-32s %12s %14s %10s\n", "shift (pressure RMSE, no R1)", "this model", "sys-id model", "thesis");
  std::map<std::string, double> got, got_sysid;
  double off_model = 0, off_sysid = 0;
  for (const auto* set : {&train, &test})
    for (const auto& r : *set) {
      got[r.name] = rmse_psi(r, fitted);
      got_sysid[r.name] = sysid_rmse_psi(r, sysid);
      if (set == &test) {
        off_model += got[r.name] / static_cast<double>(test.size());
        off_sysid += got_sysid[r.name] / static_cast<double>(test.size());
      }
      const char* thesis = r.name == "baseline 10 %" ? "0.82 psi" : r.name == "baseline 60 %" ? "2.32 psi"
                           : r.name == "over_boost_under_stroke 25 %" ? "3.60 psi" : "";
      std::printf("%-32s %8.2f psi %10.2f psi %10s\n", r.name.c_str(), got[r.name], got_sysid[r.name], thesis);
    }
  std::printf("off-nominal mean: this model %.2f psi, system-identification model %.2f psi\n", off_model, off_sysid);
  EXPECT_LE(got["baseline 10 %"], 0.82);
  EXPECT_LE(got["baseline 60 %"], 2.32);
  EXPECT_LE(got["over_boost_under_stroke 25 %"], 3.60);
  // The thesis's claim: the system-identification model is much more sensitive off-nominal.
  EXPECT_LT(2.0 * off_model, off_sysid);
}
