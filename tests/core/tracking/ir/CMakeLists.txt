hipnav_add_test(NAME ir_tracking SOURCES tof_tracker_test.cpp DEPS hipnav::ir_tracking hipnav::sim)
