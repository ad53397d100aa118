hipnav_add_test(NAME geometry
  SOURCES rigid3_test.cpp frame_graph_test.cpp pose_covariance_test.cpp paired_point_test.cpp metrics_test.cpp pivot_calibration_test.cpp axis_calibration_test.cpp
  DEPS hipnav::geometry)
