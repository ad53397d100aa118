add_executable(crash_writer crash_writer_main.cpp)
target_link_libraries(crash_writer PRIVATE hipnav::session)
target_include_directories(crash_writer PRIVATE "${HIPNAV_SOURCE_DIR}/tests")

hipnav_add_test(NAME session
  SOURCES recording_test.cpp crash_safety_test.cpp replay_source_test.cpp export_test.cpp image_coding_test.cpp
  DEPS hipnav::session hipnav::sim ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES} opencv_imgcodecs opencv_core)
target_include_directories(session_test PRIVATE ${PCL_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(session_test PRIVATE HIPNAV_CRASH_WRITER="$<TARGET_FILE:crash_writer>")
add_dependencies(session_test crash_writer)
