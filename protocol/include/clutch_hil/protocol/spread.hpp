// The spread of a run's timings (wake-up jitter, compute per tick, frame latency): the
// p50 / p99 / p99.9 / max that plant_rt, the controller and chil-proto print, computed
// one way for all three (nearest rank on the sorted samples).
#pragma once
#include <algorithm>
#include <vector>

namespace clutch_hil::protocol {

struct Spread {
  double p50 = 0, p99 = 0, p999 = 0, max = 0;
};

inline Spread spread(std::vector<double> v) {
  Spread s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto at = [&](double q) { return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))]; };
  s.p50 = at(0.5);
  s.p99 = at(0.99);
  s.p999 = at(0.999);
  s.max = v.back();
  return s;
}

}  // namespace clutch_hil::protocol
