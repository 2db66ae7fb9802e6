# plant_rt/: the high-fidelity plant. Physics (model, sensors) are pure functions; the
# simulator (sim) integrates them with CVODE; the process shell speaks CAN and LCM.
find_package(SUNDIALS 6.4 REQUIRED COMPONENTS cvode nvecserial sunlinsoldense sunmatrixdense)
find_package(tomlplusplus REQUIRED)

add_library(clutch_plant src/params.cpp src/model.cpp src/integrator.cpp src/sensors.cpp src/sim.cpp
  src/config.cpp src/profile.cpp src/thesis_profiles.cpp)
target_include_directories(clutch_plant PUBLIC include)
target_link_libraries(clutch_plant PUBLIC clutch_units fmt::fmt
  PRIVATE tomlplusplus::tomlplusplus
          SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunlinsoldense_shared SUNDIALS::sunmatrixdense_shared)

# Mapping between the simulator and the DBC messages.
# The plant on a bus: DBC mapping, the process loops, the stand-in TCU.
add_library(clutch_plant_bus src/bus_frames.cpp src/process.cpp src/profile_tcu.cpp)
target_link_libraries(clutch_plant_bus PUBLIC clutch_plant clutch_protocol PRIVATE clutch_lcm_types)

add_executable(plant_rt src/main.cpp)
target_link_libraries(plant_rt PRIVATE clutch_plant_bus clutch_lcm_types CLI11::CLI11)

# A stand-in TCU that plays a profile and answers every plant period (tests, benchmarks).
add_executable(profile_tcu tools/profile_tcu.cpp)
target_link_libraries(profile_tcu PRIVATE clutch_plant_bus CLI11::CLI11)

# Benchmark (prints figures; not a test).
add_executable(plant_bench bench/plant_bench.cpp)
target_compile_definitions(plant_bench PRIVATE CLUTCH_HIL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(plant_bench PRIVATE clutch_plant_bus CLI11::CLI11)

add_executable(plant_profiles tools/plant_profiles.cpp)
target_link_libraries(plant_profiles PRIVATE clutch_plant CLI11::CLI11)
