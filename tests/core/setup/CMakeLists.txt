hipnav_add_test(NAME setup SOURCES data_dirs_test.cpp DEPS hipnav::setup hipnav::base)
