hipnav_add_module(NAME hl2ss
  SOURCES wire.cpp video_codec.cpp unity_scene.cpp hologram_sink.cpp ahat.cpp vlc.cpp pv.cpp voice.cpp emulator.cpp source.cpp
  PUBLIC_DEPS hipnav::sensors hipnav::geometry hipnav::base hipnav::streaming
  PRIVATE_DEPS nlohmann_json::nlohmann_json opencv_core opencv_imgproc PkgConfig::Libav)
target_include_directories(hipnav_hl2ss PRIVATE ${OpenCV_INCLUDE_DIRS})
