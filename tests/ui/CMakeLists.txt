# Widget, rendering and smoke tests of the window, under an Xvfb each test binary starts for itself.
add_executable(ui_test ui_test_main.cpp plan_editing_test.cpp scene_render_test.cpp widgets_render_test.cpp app_smoke_test.cpp review_view_test.cpp monitoring_view_test.cpp)
target_link_libraries(ui_test PRIVATE hipnav::ui hipnav::sim Qt5::Widgets GTest::gmock GTest::gtest)
find_package(Qt5 5.15 REQUIRED COMPONENTS Test)
find_package(VTK 9 REQUIRED COMPONENTS ImagingCore)
target_link_libraries(ui_test PRIVATE Qt5::Test VTK::ImagingCore)
target_include_directories(ui_test PRIVATE "${HIPNAV_SOURCE_DIR}/tests")
target_compile_options(ui_test PRIVATE ${HIPNAV_WARNINGS})
target_compile_definitions(ui_test PRIVATE HIPNAV_SOURCE_DIR="${HIPNAV_SOURCE_DIR}"
  HIPNAV_TEST_DATA_DIR="${HIPNAV_SOURCE_DIR}/tests/data" HIPNAV_BASELINE_DIR="${HIPNAV_SOURCE_DIR}/tests/baselines" HIPNAV_APP="$<TARGET_FILE:hipnav>" HIPNAV_CLI="$<TARGET_FILE:hipnav-cli>")
add_dependencies(ui_test hipnav hipnav-cli)
vtk_module_autoinit(TARGETS ui_test MODULES VTK::RenderingOpenGL2 VTK::InteractionStyle VTK::RenderingFreeType)
gtest_discover_tests(ui_test TEST_PREFIX "ui/" PROPERTIES LABELS "ui;render" DISCOVERY_TIMEOUT 60)
