hipnav_add_test(NAME navigation SOURCES navigator_test.cpp calibration_test.cpp
  DEPS hipnav::navigation hipnav::sim)
