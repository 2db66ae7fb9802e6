# plant_rt/: the high-fidelity plant. Physics (model, sensors) are pure functions; the
# simulator (sim) integrates them with CVODE; the process shell speaks CAN and LCM.
find_package(SUNDIALS 6.4 REQUIRED COMPONENTS cvode nvecserial sunlinsoldense sunmatrixdense)

add_library(clutch_plant src/params.cpp src/model.cpp src/integrator.cpp src/sensors.cpp src/sim.cpp)
target_include_directories(clutch_plant PUBLIC include)
target_link_libraries(clutch_plant PUBLIC fmt::fmt
  PRIVATE SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunlinsoldense_shared SUNDIALS::sunmatrixdense_shared)
