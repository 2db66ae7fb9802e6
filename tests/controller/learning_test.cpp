// Learning across a restart (learning.hpp, store.hpp), in the closed loop with the real
// plant (CVODE) over the memory bus: a controller whose learning restarts from its
// learned-state file between two shifts learns exactly as one that never stopped; without
// the adapter's memory (a version-1 file) it does not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "closed_loop.hpp"
#include "clutch_hil/controller/learning.hpp"
#include "clutch_hil/controller/store.hpp"

using namespace clutch_hil;
namespace fs = std::filesystem;

namespace {
struct Learned {
  harness::ClosedLoopResult result;
  std::vector<controller::AdapterState> log;  // after each shift the adapter learned from
};

// x_max +10 % from K1 at half its calibration: the adapter has ground to cover, and its
// window and gain schedule are in play from the first shifts on.
Learned run_learning(const harness::LearningStore& store) {
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 14;
  cfg.plant.onc.x_max_m *= 1.1;
  const controller::ClutchModelParams calibration = cfg.controller.model;
  cfg.controller.model.k1_fill *= 0.5;
  controller::AdapterParams ap;
  ap.k_ref = Eigen::Vector2d(calibration.k1_fill, calibration.k2_fill);
  Learned r;
  cfg.after_shift = harness::learning_hook(ap, &r.log, true, store);
  r.result = harness::run_closed_loop(cfg);
  return r;
}

std::string store_path(const char* name) {
  const fs::path dir = fs::temp_directory_path() / ("clutch-learning-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}
}  // namespace

TEST(Learning, ARestartFromTheStoreChangesNothingTheAdapterDoes) {
  const Learned straight = run_learning({});
  const Learned restarted = run_learning({store_path("restarted.json"), {3, 7, 10}, false});
  const Learned version1 = run_learning({store_path("version1.json"), {3, 7, 10}, true});
  ASSERT_EQ(straight.result.shifts.size(), 14u);
  ASSERT_GE(straight.log.size(), 10u);
  ASSERT_EQ(restarted.log.size(), straight.log.size());
  // Bit for bit: theta0, the Jacobian, every detected time, every shift's figures.
  for (size_t i = 0; i < straight.log.size(); ++i) {
    EXPECT_EQ(restarted.log[i].u, straight.log[i].u) << "update " << i;
    EXPECT_EQ(restarted.log[i].jac.j, straight.log[i].jac.j) << "update " << i;
  }
  for (size_t i = 0; i < straight.result.shifts.size(); ++i) {
    const auto& a = straight.result.shifts[i].summary;
    const auto& b = restarted.result.shifts[i].summary;
    EXPECT_EQ(b.t23_s, a.t23_s) << "shift " << i;
    EXPECT_EQ(b.t34_s, a.t34_s) << "shift " << i;
    EXPECT_EQ(b.stroke_pressure_pa, a.stroke_pressure_pa) << "shift " << i;
    EXPECT_EQ(b.shift_time_s, a.shift_time_s) << "shift " << i;
  }
  // Restarted without the adapter's memory, theta0 leaves the straight run's path at the
  // first restart: what version 1 of the store cost.
  double worst = 0, at_first = 0;
  size_t first = version1.log.size();
  for (size_t i = 0; i < std::min(version1.log.size(), straight.log.size()); ++i) {
    const double d = (version1.log[i].u - straight.log[i].u).cwiseQuotient(straight.log[i].u).cwiseAbs().maxCoeff();
    if (d > 0 && first == version1.log.size()) {
      first = i;
      at_first = d;
    }
    worst = std::max(worst, d);
  }
  std::printf("theta0 restarted without the adapter's memory: off the straight run's from update %zu on (by %.1f %% "
              "there, up to %.1f %% later); with it: identical\n", first, 100 * at_first, 100 * worst);
  EXPECT_GT(worst, 0.01);
  fs::remove_all(fs::path(store_path("x")).parent_path());
}

// A version-2 file (theta0 of three) restores the adapter's memory with L2 at this
// calibration's, and leaves the Jacobian, which has no column for L2, to be re-learned from
// the model; a version-3 file restores L2 and the Jacobian as they were.
TEST(Learning, AFileWithoutTheStrokeRestoresTheRestAndRelearnsTheJacobian) {
  controller::ControllerParams p;
  controller::ControllerState s = controller::initial_controller_state(p, 0);
  controller::AdapterState a = controller::initial_adapter_state(p.model);
  a.u = controller::Theta0(0.9, 1.1, 1.0, 1.12);
  a.jacobian_ready = true;
  a.jac.j.setConstant(-0.05);
  a.updates = 9;
  a.window.push_back({{600e3, 150e3}, Eigen::Vector2d(0.12, 0.23), 0.002, 80});
  controller::apply_theta0(a, p.model);
  const controller::LearnedState v3 = controller::learned_state_of(p, s, a, 12, 4);
  const controller::ClutchModelParams drawn;
  EXPECT_NEAR(v3.stroke_m, 1.12 * (drawn.x_max_m - drawn.x_free_m), 1e-15);
  auto restore = [](const controller::LearnedState& l, std::string* note) {
    controller::ControllerParams q;
    controller::ControllerState cs = controller::initial_controller_state(q, 0);
    controller::AdapterState b = controller::initial_adapter_state(q.model);
    *note = controller::apply_learned_state(l, q, cs, b);
    return std::pair{b, q.model};
  };
  std::string note;
  auto [same, model] = restore(v3, &note);
  EXPECT_EQ(same.u, a.u);
  EXPECT_TRUE(same.jacobian_ready);
  EXPECT_EQ(same.jac.j, a.jac.j);
  EXPECT_DOUBLE_EQ(model.x_max_m, p.model.x_max_m);
  // As a version-2 file reads (store.cpp): no L2, its calibration's 0, u's 1.
  controller::LearnedState v2 = v3;
  v2.stroke_m = 0;
  v2.jacobian.col(3).setZero();
  v2.adapter->calibration[3] = 0;
  v2.adapter->u[3] = v2.adapter->u_prev[3] = 1;
  auto [old, old_model] = restore(v2, &note);
  EXPECT_EQ(old.u.head<3>(), a.u.head<3>());
  EXPECT_EQ(old.u[3], 1.0);
  EXPECT_EQ(old.updates, 9);
  EXPECT_EQ(old.window.size(), 1u);
  EXPECT_FALSE(old.jacobian_ready);  // re-learned from the model at the next update
  EXPECT_DOUBLE_EQ(old_model.x_max_m, controller::ClutchModelParams{}.x_max_m);
  EXPECT_NE(note.find("without the stroke length L2"), std::string::npos) << note;
}
