// plant_profiles: writes the thesis's open-loop profiles (thesis_profiles.hpp) as CSV
// files, e.g. `plant_profiles --dir plant_rt/profiles --pedal 0.25`.
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>

#include "clutch_hil/plant/thesis_profiles.hpp"

int main(int argc, char** argv) {
  CLI::App app{"write the thesis's open-loop command profiles as CSV"};
  std::string dir = ".";
  double pedal = 0.25;
  app.add_option("--dir", dir, "output folder")->check(CLI::ExistingDirectory);
  app.add_option("--pedal", pedal, "pedal 0..1 the profiles are calibrated for")->check(CLI::Range(0.05, 1.0));
  CLI11_PARSE(app, argc, argv);
  using namespace clutch_hil::plant;
  const char* what[] = {"Calibrated baseline (thesis 2.5): boost, stroke ramp, capacity ramp.",
                        "Over-boost: the boost lasts until the clutch has stroked.",
                        "Under-boost: the boost ends early; the clutch fills at low pressure.",
                        "Over-stroke: stroke pressure too high.",
                        "Under-stroke: stroke pressure below the return-spring preload.",
                        "Over-boost and under-stroke combined (thesis Fig. 2-11)."};
  int i = 0;
  for (ThesisProfile k : all_thesis_profiles()) {
    const std::string path = dir + "/" + profile_name(k) + ".csv";
    std::ofstream(path) << profile_csv(thesis_shape(k, pedal), what[i++]);
    std::cout << path << "\n";
  }
  return 0;
}
