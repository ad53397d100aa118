hipnav_add_test(NAME model SOURCES mesh_io_test.cpp mesh_analysis_test.cpp marker_and_primitives_test.cpp DEPS hipnav::model)
