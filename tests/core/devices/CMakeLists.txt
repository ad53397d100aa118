hipnav_add_test(NAME devices/hl2ss SOURCES hl2ss_wire_test.cpp hl2ss_vlc_test.cpp hl2ss_pv_test.cpp hl2ss_voice_test.cpp hl2ss_codec_test.cpp DEPS hipnav::hl2ss)
hipnav_add_test(NAME devices/hl2ss_live SOURCES hl2ss_live_test.cpp hl2ss_unity_test.cpp DEPS hipnav::hl2ss hipnav::sim hipnav::ir_tracking nlohmann_json::nlohmann_json)
