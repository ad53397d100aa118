hipnav_add_module(NAME hl2ss
  SOURCES wire.cpp ahat.cpp vlc.cpp voice.cpp emulator.cpp source.cpp
  PUBLIC_DEPS hipnav::sensors hipnav::geometry hipnav::base
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
