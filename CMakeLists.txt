cmake_minimum_required(VERSION 3.25)
project(clutch_hil VERSION 0.1.0 LANGUAGES C CXX)

# Hardware-in-the-loop bench for adaptive clutch-fill control over CAN. See README.md.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CLUTCH_HIL_WERROR "Treat warnings as errors (CI)" OFF)
option(CLUTCH_HIL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(CLUTCH_HIL_PYTHON "${CMAKE_SOURCE_DIR}/.venv/bin/python" CACHE FILEPATH
    "Python of the project venv (cantools for code generation, pytest for tests)")
if(NOT EXISTS "${CLUTCH_HIL_PYTHON}")
  message(FATAL_ERROR "No project venv at ${CLUTCH_HIL_PYTHON}: run scripts/setup first "
                      "(or pass -DCLUTCH_HIL_PYTHON=/path/to/python with cantools installed)")
endif()

add_compile_options(-Wall -Wextra)
if(CLUTCH_HIL_WERROR)
  add_compile_options(-Werror)
endif()
if(CLUTCH_HIL_SANITIZE)
  # -O1, as the AddressSanitizer documentation advises for a usable speed. At the Debug
  # build's -O0 (Eigen's expression templates left uninlined) the unit tests ran ~7.6x
  # their host time: CI's ASan stage took 844 of its 1455 s (build 180 s, tests 664 s).
  # At -O1, building only the unit-test executables (the asan build preset's target
  # unit_tests, tests/CMakeLists.txt): 223 + 140 s. The checks are the same (a heap
  # overflow and a signed overflow are still reported), and assertions stay on (no NDEBUG).
  add_compile_options(-O1 -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_program(LCM_GEN lcm-gen REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

enable_testing()
add_subdirectory(units)
add_subdirectory(protocol)
add_subdirectory(plant_rt)
add_subdirectory(controller)
add_subdirectory(tests)
