hipnav_add_test(NAME plan SOURCES plan_test.cpp anatomy_test.cpp DEPS hipnav::plan)
