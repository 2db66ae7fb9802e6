// "value unit" strings of the config files into SI, and every way one can be wrong.
#include "clutch_hil/units/quantity.hpp"

#include <gtest/gtest.h>

using namespace clutch_hil::units;

TEST(Quantity, ConvertsToSi) {
  EXPECT_DOUBLE_EQ(quantity_si("2 mm", Dim::kLength, "x"), 2e-3);
  EXPECT_NEAR(quantity_si("20 psi", Dim::kPressure, "p"), 137895.14586, 1e-4);
  EXPECT_DOUBLE_EQ(quantity_si("45 ms", Dim::kTime, "t"), 0.045);
  EXPECT_DOUBLE_EQ(quantity_si("60 kPa/s", Dim::kPressureRate, "s2"), 60e3);
  EXPECT_DOUBLE_EQ(quantity_si("1.2e-10 m3/(s*Pa)", Dim::kFlowLaminar, "k1"), 1.2e-10);
  EXPECT_DOUBLE_EQ(quantity_si("25 %", Dim::kFraction, "f"), 0.25);
  EXPECT_DOUBLE_EQ(quantity_si("3.5", Dim::kForce, "f0"), 3.5);  // bare: SI
}

TEST(Quantity, NamesWhatIsWrong) {
  auto message = [](const char* text, Dim d) {
    try {
      quantity_si(text, d, "shaper.boost");
    } catch (const QuantityError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("fast", Dim::kTime), "shaper.boost = \"fast\" does not start with a number");
  EXPECT_EQ(message("20 psi", Dim::kTime),
            "shaper.boost = \"20 psi\": 'psi' is a pressure (Pa), but shaper.boost is a time (s)");
  EXPECT_EQ(message("2 furlongs", Dim::kLength), "shaper.boost = \"2 furlongs\": unknown unit 'furlongs' (expected a length (m))");
  EXPECT_EQ(message("2 mm extra", Dim::kLength), "shaper.boost = \"2 mm extra\": write one unit, as \"2 mm\"");
}
