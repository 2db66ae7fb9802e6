# controller/: one unit per concept (estimator, shaper, closed loop, adapter, sequencer,
# store); control laws are pure functions of state, inputs, parameters and time.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)

add_library(clutch_controller src/bvls.cpp src/jacobian.cpp src/store.cpp src/estimator.cpp)
target_include_directories(clutch_controller PUBLIC include)
target_link_libraries(clutch_controller PUBLIC Eigen3::Eigen fmt::fmt PRIVATE ZLIB::ZLIB nlohmann_json::nlohmann_json)

# Solves bounded least-squares problems given as JSON lines (for the scipy cross-check).
add_executable(bvls_check tools/bvls_check.cpp)
target_link_libraries(bvls_check PRIVATE clutch_controller nlohmann_json::nlohmann_json)
