hipnav_add_test(NAME navigation SOURCES navigator_test.cpp calibration_test.cpp hand_eye_views_test.cpp pv_calibration_test.cpp live_session_test.cpp navigator_depth_test.cpp pose_track_test.cpp
  DEPS hipnav::navigation hipnav::sim hipnav::robot hipnav::setup)
# The 'Author + Obstacle' run, live in lockstep (the arm commanded by the workstation; times in simulated time).
hipnav_add_test(NAME occlusion_avoidance SOURCES occlusion_avoidance_test.cpp
  DEPS hipnav::navigation hipnav::sim hipnav::robot hipnav::setup LABELS integration)
