// plant_bench: figures of the plant's cost, printed (not asserted: shared machines are
// noisy; compare the figures of one run with each other).
//   1. compute time per 1 ms tick (p50, p99, max) over a sequence of baseline shifts,
//      in process, without I/O;
//   2. CVODE steps and right-hand-side evaluations per simulated second;
//   3. lockstep speed as a multiple of real time, through the real codec, E2E and
//      receivers, over the in-memory bus, with a stand-in TCU answering at once;
//   4. the same over the socketcand hub on loopback TCP (a bus with real sockets).
//
//   plant_bench [--shifts N] [--profile CSV]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "clutch_hil/plant/process.hpp"
#include "clutch_hil/plant/profile_tcu.hpp"
#include "clutch_hil/protocol/memory_bus.hpp"
#include "clutch_hil/protocol/socketcand.hpp"

namespace plant = clutch_hil::plant;
namespace proto = clutch_hil::protocol;
using Clock = std::chrono::steady_clock;

namespace {

double pct(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

// Lockstep between run_plant() and a ProfileTcu thread over two transports of one bus.
void lockstep_over(const char* label, std::unique_ptr<proto::Transport> plant_side,
                   std::unique_ptr<proto::Transport> tcu_side, const plant::PlantParams& p, const plant::Profile& prof) {
  plant::PlantSim sim(p, 1);
  std::atomic<bool> tcu_stop{false};
  std::thread tcu([&] {
    plant::ProfileTcu t(prof);
    tcu_side->set_filters(plant::ProfileTcu::filters());
    while (!tcu_stop && !t.done()) {
      proto::TimedFrame tf;
      if (tcu_side->receive(tf, std::chrono::milliseconds(50)) != proto::IoStatus::kOk) continue;
      if (auto cmd = t.on_frame(tf, tf.timestamp_ns)) tcu_side->send(*cmd);
    }
  });
  plant::RunOptions opt;
  opt.mode = plant::RunMode::kLockstep;
  const auto r = plant::run_plant(sim, plant_side.get(), nullptr, opt);
  tcu_stop = true;
  tcu.join();
  fmt::print("lockstep over {:<22} {:8.3f} s simulated in {:7.3f} s wall: {:6.1f}x real time ({} frames, {} commands, {} rejected){}\n",
             label, r.sim_s, r.wall_s, r.sim_s / r.wall_s, r.frames_sent, r.commands.accepted, r.commands.rejected_total(),
             r.error.empty() ? "" : " ERROR " + r.error);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"plant_rt benchmark"};
  int shifts = 10;
  std::string profile_path = std::string(CLUTCH_HIL_SOURCE_DIR) + "/plant_rt/profiles/baseline.csv";
  app.add_option("--shifts", shifts)->check(CLI::PositiveNumber);
  app.add_option("--profile", profile_path)->check(CLI::ExistingFile);
  CLI11_PARSE(app, argc, argv);
  const plant::Profile prof = plant::Profile::load(profile_path);
  plant::PlantParams p;
  p.sequence.repetitions = shifts;

  {  // 1 + 2: the simulator alone
    plant::PlantSim sim(p, 1);
    std::vector<double> tick_us;
    const auto t0 = Clock::now();
    while (!sim.done()) {
      const bool resetting = sim.phase() == plant::SequencePhase::kResetting;
      const auto pt = prof.at(resetting ? 0.0 : sim.time_s() - sim.current_shift().start_s);
      sim.set_command(resetting ? 0.0 : pt.onc_pa, pt.ofg_pa);
      const auto a = Clock::now();
      sim.step();
      tick_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - a).count());
    }
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    const auto st = sim.integrator_stats();
    fmt::print("plant alone: {} shifts, {:.3f} s simulated in {:.3f} s wall ({:.1f}x real time)\n", shifts, sim.time_s(), wall,
               sim.time_s() / wall);
    fmt::print("compute per {:.0f} ms tick: p50 {:.1f} us, p99 {:.1f} us, max {:.1f} us\n", p.tick_s * 1e3, pct(tick_us, 0.5),
               pct(tick_us, 0.99), *std::max_element(tick_us.begin(), tick_us.end()));
    fmt::print("CVODE per simulated second: {:.0f} steps, {:.0f} RHS evaluations; {} roots, {} mode switches in all\n",
               static_cast<double>(st.steps) / sim.time_s(), static_cast<double>(st.rhs_evals) / sim.time_s(),
               st.root_returns, sim.mode_switches());
  }
  {  // 3: in-memory bus
    auto bus = proto::MemoryBus::create("mem0");
    lockstep_over("the in-memory bus", bus->connect(), bus->connect(), p, prof);
  }
  {  // 4: socketcand hub on loopback
    proto::socketcand::Hub hub("127.0.0.1", 0);
    std::atomic<bool> stop{false};
    std::thread ht([&] { hub.run(stop); });
    const proto::socketcand::Url url{"127.0.0.1", hub.port(), "vcan0"};
    auto a = std::make_unique<proto::socketcand::Client>(url);
    auto b = std::make_unique<proto::socketcand::Client>(url);
    std::this_thread::sleep_for(std::chrono::milliseconds(80));
    lockstep_over("the socketcand hub", std::move(a), std::move(b), p, prof);
    stop = true;
    ht.join();
  }
  return 0;
}
