// bvls_check: reads bounded least-squares problems as JSON lines
//   {"a": [[...], ...], "b": [...], "lo": [...], "hi": [...]}
// (null for an infinite bound) and writes {"x": [...], "status": "...", "iterations": N}
// per line: the C++ solver's side of the scipy cross-check.
#include <iostream>
#include <limits>
#include <string>

#include <nlohmann/json.hpp>

#include "clutch_hil/controller/bvls.hpp"

using nlohmann::json;

int main() {
  std::string line;
  int lineno = 0;
  while (std::getline(std::cin, line)) {
    ++lineno;
    try {
      const json j = json::parse(line);
      const auto& rows = j.at("a");
      const Eigen::Index m = static_cast<Eigen::Index>(rows.size());
      const Eigen::Index n = static_cast<Eigen::Index>(rows.at(0).size());
      Eigen::MatrixXd a(m, n);
      Eigen::VectorXd b(m), lo(n), hi(n);
      for (Eigen::Index r = 0; r < m; ++r)
        for (Eigen::Index c = 0; c < n; ++c) a(r, c) = rows.at(static_cast<size_t>(r)).at(static_cast<size_t>(c)).get<double>();
      for (Eigen::Index r = 0; r < m; ++r) b[r] = j.at("b").at(static_cast<size_t>(r)).get<double>();
      const double inf = std::numeric_limits<double>::infinity();
      for (Eigen::Index c = 0; c < n; ++c) {
        const auto& l = j.at("lo").at(static_cast<size_t>(c));
        const auto& h = j.at("hi").at(static_cast<size_t>(c));
        lo[c] = l.is_null() ? -inf : l.get<double>();
        hi[c] = h.is_null() ? inf : h.get<double>();
      }
      const auto res = clutch_hil::controller::bvls(a, b, lo, hi);
      json out;
      out["x"] = std::vector<double>(res.x.data(), res.x.data() + res.x.size());
      out["status"] = res.status == clutch_hil::controller::BvlsStatus::kOptimal ? "optimal"
                      : res.status == clutch_hil::controller::BvlsStatus::kIterationLimit ? "iteration_limit"
                                                                                          : "bad_input";
      out["iterations"] = res.iterations;
      std::cout << out.dump() << "\n";
    } catch (const std::exception& e) {
      std::cerr << "bvls_check: line " << lineno << ": " << e.what() << "\n";
      return 1;
    }
  }
  return 0;
}
