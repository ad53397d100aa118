hipnav_add_test(NAME evaluation SOURCES statistics_test.cpp DEPS hipnav::evaluation)
