hipnav_add_module(NAME geometry
  SOURCES rigid3.cpp frame_graph.cpp pose_covariance.cpp paired_point.cpp metrics.cpp pose_json.cpp pivot_calibration.cpp axis_calibration.cpp tre.cpp
  PUBLIC_DEPS hipnav::base Eigen3::Eigen)
