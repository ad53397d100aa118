# The camera test reads the reference tag images with OpenCV and finds the tags with the apriltag library.
hipnav_add_test(NAME sim SOURCES operating_room_test.cpp camera_render_test.cpp sim_source_test.cpp digitizer_study_test.cpp
  DEPS hipnav::sim hipnav::session apriltag::apriltag opencv_core opencv_imgcodecs)
target_include_directories(sim_test PRIVATE ${OpenCV_INCLUDE_DIRS})
