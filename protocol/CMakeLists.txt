# protocol/: the only place a frame or a trace message is defined.
#  - clutch_hil.dbc -> cantools C bit packing + gen_messages.py typed C++ layer
#  - lcm/*.lcm      -> lcm-gen C++ and Python types
set(GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(DBC ${CMAKE_CURRENT_SOURCE_DIR}/clutch_hil.dbc)
file(MAKE_DIRECTORY ${GEN}/c ${GEN}/cpp ${GEN}/lcm ${GEN}/python)

add_custom_command(
  OUTPUT ${GEN}/c/clutch_hil.c ${GEN}/c/clutch_hil.h
  COMMAND ${CLUTCH_HIL_PYTHON} -m cantools generate_c_source ${DBC} --database-name clutch_hil -o ${GEN}/c
  DEPENDS ${DBC}
  COMMENT "cantools: C codec from clutch_hil.dbc")
add_custom_command(
  OUTPUT ${GEN}/cpp/clutch_hil_messages.hpp ${GEN}/cpp/clutch_hil_messages.cpp
  COMMAND ${CLUTCH_HIL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/gen_messages.py ${DBC} clutch_hil
          ${GEN}/cpp/clutch_hil_messages.hpp ${GEN}/cpp/clutch_hil_messages.cpp
  DEPENDS ${DBC} ${CMAKE_CURRENT_SOURCE_DIR}/gen_messages.py
  COMMENT "gen_messages.py: typed C++ messages from clutch_hil.dbc")

add_library(clutch_protocol
  src/e2e.cpp src/receiver.cpp src/transport.cpp src/socketcan.cpp src/socketcand.cpp
  src/memory_bus.cpp src/frame_log.cpp
  ${GEN}/c/clutch_hil.c ${GEN}/cpp/clutch_hil_messages.cpp)
# cantools' generated C is not ours to fix: keep its warnings out of -Werror.
set_source_files_properties(${GEN}/c/clutch_hil.c PROPERTIES COMPILE_OPTIONS "-Wno-error")
target_include_directories(clutch_protocol PUBLIC include ${GEN}/cpp PRIVATE ${GEN}/c)
target_link_libraries(clutch_protocol PUBLIC fmt::fmt Threads::Threads)

# LCM trace types (DESIGN.md section 2). lcm-gen 1.3.1 defaults to C++98: ask for C++11.
file(GLOB LCM_TYPES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lcm/*.lcm)
set(LCM_OUT "")
foreach(t ${LCM_TYPES})
  get_filename_component(n ${t} NAME_WE)
  list(APPEND LCM_OUT ${GEN}/lcm/clutch_hil/${n}.hpp ${GEN}/python/clutch_hil/${n}.py)
endforeach()
add_custom_command(
  OUTPUT ${LCM_OUT}
  COMMAND ${LCM_GEN} --cpp --cpp-std c++11 --cpp-hpath ${GEN}/lcm --python --ppath ${GEN}/python ${LCM_TYPES}
  DEPENDS ${LCM_TYPES}
  COMMENT "lcm-gen: C++ and Python trace types")
add_custom_target(clutch_lcm_gen DEPENDS ${LCM_OUT})
add_library(clutch_lcm_types INTERFACE)
add_dependencies(clutch_lcm_types clutch_lcm_gen)
target_include_directories(clutch_lcm_types INTERFACE ${GEN}/lcm)
target_link_libraries(clutch_lcm_types INTERFACE PkgConfig::LCM)
set(CLUTCH_LCM_PYTHONPATH ${GEN}/python PARENT_SCOPE)

add_executable(chil-proto tools/chil_proto.cpp)
target_link_libraries(chil-proto PRIVATE clutch_protocol clutch_lcm_types CLI11::CLI11 nlohmann_json::nlohmann_json)
