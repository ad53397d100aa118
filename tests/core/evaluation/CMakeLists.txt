hipnav_add_test(NAME evaluation SOURCES statistics_test.cpp trial_errors_test.cpp DEPS hipnav::evaluation hipnav::guidance)
