hipnav_add_module(NAME navigation
  SOURCES calibration.cpp drill_calibrator.cpp hand_eye_views.cpp depth_colour_calibration.cpp pv_calibration.cpp head_pose.cpp pose_track.cpp anchored_tracking.cpp camera_tracking.cpp view_keeper.cpp navigator.cpp live_session.cpp
  PUBLIC_DEPS hipnav::guidance hipnav::registration hipnav::robot hipnav::fiducial_tracking hipnav::sensors hipnav::model hipnav::plan nlohmann_json::nlohmann_json
  PRIVATE_DEPS hipnav::ir_tracking)
