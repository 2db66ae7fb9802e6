# controller/: one unit per concept (estimator, shaper, closed loop, adapter, sequencer,
# store); control laws are pure functions of state, inputs, parameters and time.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)

add_library(clutch_controller src/bvls.cpp src/jacobian.cpp src/store.cpp src/estimator.cpp src/feedback.cpp
  src/shaper.cpp src/driveline_observer.cpp src/onset_glr.cpp src/closed_loop.cpp src/shift_controller.cpp src/adapter.cpp
  src/f0_identification.cpp src/learning.cpp)
# The controller on a bus (DBC frames in, commands out).
add_library(clutch_controller_bus src/bus_port.cpp)
target_link_libraries(clutch_controller_bus PUBLIC clutch_controller clutch_protocol)
target_include_directories(clutch_controller PUBLIC include)
target_link_libraries(clutch_controller PUBLIC Eigen3::Eigen fmt::fmt Threads::Threads PRIVATE ZLIB::ZLIB nlohmann_json::nlohmann_json)

# Solves bounded least-squares problems given as JSON lines (for the scipy cross-check).
add_executable(bvls_check tools/bvls_check.cpp)
target_link_libraries(bvls_check PRIVATE clutch_controller nlohmann_json::nlohmann_json)

# The in-process closed loop (plant + controller over the memory bus): tests, campaigns.
add_library(clutch_closed_loop harness/closed_loop.cpp)
target_include_directories(clutch_closed_loop PUBLIC harness)
target_link_libraries(clutch_closed_loop PUBLIC clutch_controller_bus clutch_plant_bus)

# The controller's config file (TOML, values with units): the binary's and campaign_run's.
find_package(tomlplusplus REQUIRED)
add_library(clutch_controller_config src/config.cpp)
target_link_libraries(clutch_controller_config PUBLIC clutch_controller PRIVATE clutch_units tomlplusplus::tomlplusplus)

add_executable(controller src/main.cpp)
target_link_libraries(controller PRIVATE clutch_controller_bus clutch_controller_config clutch_lcm_types CLI11::CLI11)

# One robustness-campaign run (scripts/hil campaign runs many in parallel).
add_executable(campaign_run tools/campaign_run.cpp)
target_link_libraries(campaign_run PRIVATE clutch_closed_loop clutch_controller_config CLI11::CLI11 nlohmann_json::nlohmann_json)
