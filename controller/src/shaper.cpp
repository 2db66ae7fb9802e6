#include "clutch_hil/controller/shaper.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace clutch_hil::controller {

ShaperState shaper_start(double t_s, double oil_temp_c, const ClutchModelParams& model, const ShaperParams& p,
                         double dt_s) {
  ShaperState s;
  s.start_s = t_s;
  s.oil_temp_c = oil_temp_c;
  s.cap_scale = p.adaptive ? boost_cap_temperature_scale(model, p, oil_temp_c, dt_s) : 1.0;
  return s;
}

double model_boost_contact_s(const ClutchModelParams& model, const ShaperParams& p, double oil_temp_c, double dt_s) {
  EstimatorState e = initial_estimator_state(model, 0);
  const auto ticks = static_cast<int>(std::ceil(p.boost_max_s / dt_s));
  for (int k = 0; k < ticks && e.t23_s < 0; ++k) e = estimator_step(e, p.boost_pa, oil_temp_c, dt_s, model);
  return e.t23_s >= 0 ? e.t23_s - e.fill_start_s : -1.0;
}

double boost_cap_temperature_scale(const ClutchModelParams& model, const ShaperParams& p, double oil_temp_c, double dt_s) {
  if (!p.cap_follows_temperature || oil_temp_c == model.region1_ref_temp_c) return 1.0;
  const double here = model_boost_contact_s(model, p, oil_temp_c, dt_s);
  const double ref = model_boost_contact_s(model, p, model.region1_ref_temp_c, dt_s);
  return here > 0 && ref > 0 ? here / ref : 1.0;
}

double estimated_stroke_pressure_pa(const ClutchModelParams& m) { return model_pressure_pa(m, m.x_free_m); }

double shaper_command(ShaperState& s, const EstimatorState& est, const ClutchModelParams& model, bool t23_detected,
                      double t, double dt, const Theta1& th, const ShaperParams& p) {
  const bool capacity = t23_detected || est.t23_s >= 0;
  if (s.stage == ShaperStage::kBoost) {
    bool end = false;
    if (p.adaptive) {
      const bool lower =
          p.boost_end_x_fraction > 0
              ? est.region >= 2 && est.x_m <= model.x_free_m + p.boost_end_x_fraction * region2_stroke_m(model)
              : est.region >= 2 && est.p_pa >= estimated_stroke_pressure_pa(model) - th.eps_s_pa;
      const bool learned_cap = th.boost_cap_s > 0;
      const double cap = (learned_cap ? th.boost_cap_s : p.first_boost_cap_s) * s.cap_scale;
      const bool capped = p.learn_boost_cap && cap > 0 && t - s.start_s >= cap;
      end = lower || capacity || t - s.start_s >= p.boost_max_s || capped;
      s.approach = capped && !learned_cap && !lower && !capacity && p.approach_pa > 0;
      s.model_ended = lower && !capacity;
    } else {
      end = t - s.start_s >= p.baseline_boost_s;
    }
    if (!end) return p.boost_pa;
    s.stage = ShaperStage::kStroke;
    s.boost_end_s = t;
    s.approach_start_s = t;
    s.p_s_cmd_pa = !p.adaptive ? p.baseline_p_s_pa : (p.learn_p_s ? th.p_s_pa - p.undershoot_pa : th.p_s_pa);
  }
  // The adaptive shaper trusts the model's t23 or the detected one; the baseline its
  // calibrated fill time (or, without one, torque feedback).
  if (s.stage == ShaperStage::kStroke && p.adaptive && !s.approach && !s.overdue && !capacity && p.stroke_max_s > 0 &&
      t - s.boost_end_s >= p.stroke_max_s) {
    // Overdue: the approach takes the piston on from here (shaper.hpp, stroke_max_s).
    s.overdue = true;
    s.approach = p.approach_pa > 0;
    s.approach_start_s = t;
  }
  const bool approach_filled = s.approach && p.approach_fill_s > 0 && t - s.approach_start_s >= p.approach_fill_s;
  const bool filled = p.adaptive ? capacity || approach_filled || (s.overdue && !s.approach)
                                 : p.baseline_fill_s > 0 ? t - s.start_s >= p.baseline_fill_s : t23_detected;
  if (s.stage == ShaperStage::kStroke && filled) s.stage = ShaperStage::kDone;
  if (s.stage == ShaperStage::kStroke && p.adaptive && p.learn_p_s && s.converged_p_s_pa < 0) {
    // Under-stroke technique: raise P_s while the model piston goes back; the value at
    // which it has moved forward again for a few ticks is this shift's P_s.
    if (est.reversed) {
      s.reversed_seen = true;
      s.forward_ticks = 0;
      s.p_s_cmd_pa += p.raise_paps * dt;
    } else if (s.reversed_seen && est.dxdt_mps < 0) {
      if (++s.forward_ticks >= 3) s.converged_p_s_pa = s.p_s_cmd_pa;
    }
  }
  const double stroke_pa = s.p_s_cmd_pa + th.s2_paps * (t - s.boost_end_s);
  return s.approach ? std::max(stroke_pa, p.approach_pa) : stroke_pa;
}

Theta1 learn_stroke_pressure(const Theta1& th, std::vector<double>& samples, const ShaperState& s, const ShaperParams& p) {
  Theta1 n = th;
  if (!p.adaptive || !p.learn_p_s || s.converged_p_s_pa <= 0) return n;
  samples.push_back(s.converged_p_s_pa);
  while (static_cast<int>(samples.size()) > p.average_shifts) samples.erase(samples.begin());
  n.p_s_pa = std::accumulate(samples.begin(), samples.end(), 0.0) / static_cast<double>(samples.size());
  return n;
}

double boost_to_approach_flow_ratio(const ClutchModelParams& model, const ShaperParams& p, double oil_temp_c) {
  const double ps = estimated_stroke_pressure_pa(model);
  if (p.approach_pa <= ps || p.boost_pa <= p.approach_pa) return 1.0;
  return model_flow_m3ps(model, p.boost_pa - ps, oil_temp_c) / model_flow_m3ps(model, p.approach_pa - ps, oil_temp_c);
}

Theta1 learn_boost_cap(const Theta1& th, std::vector<double>& samples, const ShaperState& s, double t23_s,
                       const ClutchModelParams& model, const ShaperParams& p) {
  Theta1 n = th;
  if (!p.adaptive || !p.learn_boost_cap || !(t23_s > 0)) return n;
  const bool crawled = s.model_ended && s.boost_end_s >= 0 && p.boost_cap_crawl_s > 0 &&
                       t23_s - (s.boost_end_s - s.start_s) > p.boost_cap_crawl_s;
  if (crawled) return n;
  double sample_s = t23_s;
  if (p.boost_cap_from_approach && s.approach && !s.overdue && s.boost_end_s >= 0) {
    const double at_chamber_s = s.boost_end_s - s.start_s + model.delay_s;
    if (t23_s > at_chamber_s) sample_s = at_chamber_s + (t23_s - at_chamber_s) / boost_to_approach_flow_ratio(model, p, s.oil_temp_c);
  }
  samples.push_back(sample_s / s.cap_scale);
  while (static_cast<int>(samples.size()) > std::max(1, p.boost_cap_shifts)) samples.erase(samples.begin());
  std::vector<double> v = samples;
  std::sort(v.begin(), v.end());
  const size_t k = v.size();
  const double median = k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
  n.boost_cap_s = median - p.boost_cap_lead_s;
  return n;
}

Theta1 follow_theta0(const Theta1& th, std::vector<double>& samples, const ClutchModelParams& model) {
  Theta1 n = th;
  n.p_s_pa = estimated_stroke_pressure_pa(model);
  samples.clear();
  return n;
}

}  // namespace clutch_hil::controller
