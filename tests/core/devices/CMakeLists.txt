hipnav_add_test(NAME devices/hl2ss SOURCES hl2ss_wire_test.cpp hl2ss_vlc_test.cpp hl2ss_pv_test.cpp hl2ss_voice_test.cpp hl2ss_codec_test.cpp DEPS hipnav::hl2ss)
hipnav_add_test(NAME devices/hl2ss_live SOURCES hl2ss_live_test.cpp hl2ss_unity_test.cpp DEPS hipnav::hl2ss hipnav::sim hipnav::ir_tracking nlohmann_json::nlohmann_json)
hipnav_add_test(NAME devices/openni2 SOURCES openni2_test.cpp openni2_oni_test.cpp DEPS hipnav::openni2 hipnav::openni2_cameras hipnav::sim hipnav::session nlohmann_json::nlohmann_json)
# OpenNI2's headers for the test that plays an export with the plain OpenNI2 API.
target_include_directories(devices_openni2_test PRIVATE ${OPENNI2_INCLUDE_DIR})
