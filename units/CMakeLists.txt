# units/: "value unit" strings of the config files into SI (plant and controller configs).
add_library(clutch_units src/quantity.cpp)
target_include_directories(clutch_units PUBLIC include)
target_link_libraries(clutch_units PUBLIC fmt::fmt)
