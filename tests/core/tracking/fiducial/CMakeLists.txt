hipnav_add_test(NAME fiducial_tracking SOURCES fiducial_test.cpp
  DEPS hipnav::fiducial_tracking hipnav::sim opencv_core opencv_imgcodecs)
target_include_directories(fiducial_tracking_test PRIVATE ${OpenCV_INCLUDE_DIRS})
