hipnav_add_test(NAME ir_tracking SOURCES steps_test.cpp tof_tracker_test.cpp DEPS hipnav::ir_tracking hipnav::sim)
hipnav_add_test(NAME ir_integrity SOURCES integrity_test.cpp DEPS hipnav::ir_tracking hipnav::navigation hipnav::sim LABELS slow)
