# The workstation's live session set up from a scenario or a recording (the only module that knows both the
# simulator and the navigator; trackers never see the simulator's truth).
hipnav_add_module(NAME setup
  SOURCES live_setup.cpp
  PUBLIC_DEPS hipnav::navigation hipnav::plan hipnav::model hipnav::registration
  PRIVATE_DEPS hipnav::sim hipnav::session hipnav::robot hipnav::hl2ss nlohmann_json::nlohmann_json)
target_compile_definitions(hipnav_setup PRIVATE HIPNAV_SOURCE_DIR="${HIPNAV_SOURCE_DIR}")
