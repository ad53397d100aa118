hipnav_add_test(NAME navigation SOURCES navigator_test.cpp calibration_test.cpp live_session_test.cpp navigator_depth_test.cpp
  occlusion_avoidance_test.cpp
  DEPS hipnav::navigation hipnav::sim hipnav::robot hipnav::setup)
