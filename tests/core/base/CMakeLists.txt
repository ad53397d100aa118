hipnav_add_test(NAME base SOURCES json_reader_test.cpp csv_test.cpp user_dirs_test.cpp file_io_test.cpp DEPS hipnav::base)
