# ctest labels: unit (no network, no clock), integration (real binaries and peers on
# loopback or in a private network namespace), vcan (real SocketCAN; run in the VM).
find_package(GTest REQUIRED)
include(GoogleTest)

# The unit-labelled executables, gathered under one target: the asan build preset builds
# only `unit_tests`, so an executable added here with this function is built (and run)
# under the sanitizers too, where one missing from a hand-kept list would be skipped.
add_custom_target(unit_tests)
function(add_unit_tests target)
  gtest_discover_tests(${target} PROPERTIES LABELS unit DISCOVERY_TIMEOUT 30)
  add_dependencies(unit_tests ${target})
endfunction()

add_executable(protocol_unit_tests
  protocol/e2e_test.cpp protocol/codec_test.cpp protocol/receiver_test.cpp
  protocol/frame_log_test.cpp protocol/memory_bus_test.cpp protocol/lcm_memq_test.cpp)
target_link_libraries(protocol_unit_tests PRIVATE clutch_protocol clutch_lcm_types GTest::gtest_main)
add_unit_tests(protocol_unit_tests)

# The hub and client over loopback TCP: real sockets, so integration.
add_executable(protocol_socketcand_tests protocol/socketcand_test.cpp)
target_link_libraries(protocol_socketcand_tests PRIVATE clutch_protocol GTest::gtest_main)
gtest_discover_tests(protocol_socketcand_tests PROPERTIES LABELS integration DISCOVERY_TIMEOUT 30)

add_executable(protocol_vcan_tests protocol/socketcan_vcan_test.cpp)
target_link_libraries(protocol_vcan_tests PRIVATE clutch_protocol GTest::gtest_main)
gtest_discover_tests(protocol_vcan_tests PROPERTIES LABELS vcan DISCOVERY_TIMEOUT 30)

# Python tests against real peers (cantools, autosar-e2e, python-can, lcm-logger).
set(PYTEST_ENV
  "CHIL_BUILD_DIR=${CMAKE_BINARY_DIR}"
  "CHIL_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
  "PYTHONPATH=${CLUTCH_LCM_PYTHONPATH}"
  "PATH=${CMAKE_SOURCE_DIR}/.venv/bin:$ENV{PATH}")
function(add_pytest name file label)
  # -s: tests print the figures they measured; ctest keeps them in its log.
  add_test(NAME ${name} COMMAND ${CLUTCH_HIL_PYTHON} -m pytest -q -s -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/${file}
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES LABELS ${label} ENVIRONMENT "${PYTEST_ENV}" TIMEOUT 300)
endfunction()
add_pytest(py_dbc_cantools protocol/test_dbc_cantools.py integration)
add_pytest(py_socketcand_python_can protocol/test_socketcand_python_can.py integration)
add_pytest(py_lcm_logger protocol/test_lcm_logger.py integration)
add_pytest(py_vcan_can_utils protocol/test_vcan_can_utils.py vcan)

# UBSan's vptr check flags the callback trampoline of LCM 1.3.1's own C++ header
# (lcm-cpp-impl.hpp, LCMMHSubscription::cb_func) although the decoded values are right;
# it is not ours to fix, so that one check is off for the one file that subscribes.
if(CLUTCH_HIL_SANITIZE)
  set_source_files_properties(protocol/lcm_memq_test.cpp PROPERTIES COMPILE_OPTIONS "-fno-sanitize=vptr")
endif()

# plant_rt physics and simulator: real CVODE, no clock, no network.
add_executable(plant_unit_tests plant/quasi_static_test.cpp plant/energy_test.cpp plant/tolerance_test.cpp
  plant/off_nominal_profiles_test.cpp plant/configs_and_sensors_test.cpp plant/friction_test.cpp)
target_compile_definitions(plant_unit_tests PRIVATE CLUTCH_HIL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(plant_unit_tests PRIVATE clutch_plant GTest::gtest_main)
add_unit_tests(plant_unit_tests)
add_pytest(py_plant_process plant/test_plant_process.py integration)
add_pytest(py_plant_vcan plant/test_plant_vcan.py vcan)
add_pytest(py_bvls_scipy controller/test_bvls_scipy.py integration)

add_executable(units_tests units/quantity_test.cpp)
target_link_libraries(units_tests PRIVATE clutch_units GTest::gtest_main)
add_unit_tests(units_tests)

add_executable(controller_unit_tests controller/bvls_test.cpp controller/jacobian_test.cpp controller/store_test.cpp
  controller/estimator_test.cpp controller/sequencer_test.cpp controller/adapter_test.cpp controller/feedback_test.cpp
  controller/driveline_observer_test.cpp controller/f0_identification_test.cpp controller/shaper_test.cpp
  controller/region3_drive_test.cpp)
# zlib and JSON: the store tests forge files with a valid checksum around a bad value.
find_package(ZLIB REQUIRED)
target_link_libraries(controller_unit_tests PRIVATE clutch_controller GTest::gtest_main ZLIB::ZLIB nlohmann_json::nlohmann_json)
add_unit_tests(controller_unit_tests)

# Controller model against the real plant (both libraries, real CVODE): Table 2.1.
find_package(NLopt REQUIRED)
add_executable(controller_plant_tests controller/model_validation_test.cpp)
target_link_libraries(controller_plant_tests PRIVATE clutch_controller clutch_plant NLopt::nlopt GTest::gtest_main)
add_unit_tests(controller_plant_tests)
add_executable(closed_loop_tests controller/closed_loop_test.cpp controller/learning_test.cpp)
target_link_libraries(closed_loop_tests PRIVATE clutch_closed_loop GTest::gtest_main)
add_unit_tests(closed_loop_tests)
add_pytest(py_controller_process controller/test_controller_process.py integration)
add_pytest(py_hil_demo test_hil_demo.py integration)
add_pytest(py_hil_campaign test_hil_campaign.py integration)
add_pytest(py_hil_vcan test_hil_vcan.py vcan)
add_pytest(py_hil_hub test_hil_hub.py integration)
add_pytest(py_bench test_bench.py integration)
# Both run the plant in real time on a 2 ms period. Beside another test on a 2-core machine
# its wake-ups came up to 75 ms late (CI, py_hil_hub beside py_bench and
# py_controller_process: 5922 of 15979 ticks late), past the controller's 20 ms staleness,
# so the controller rightly abandoned the shifts. Alone they keep the period.
set_tests_properties(py_hil_hub py_bench PROPERTIES RUN_SERIAL TRUE)
