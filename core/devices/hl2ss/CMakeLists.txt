hipnav_add_module(NAME hl2ss
  SOURCES wire.cpp ahat.cpp vlc.cpp emulator.cpp source.cpp
  PUBLIC_DEPS hipnav::sensors hipnav::geometry hipnav::base)
