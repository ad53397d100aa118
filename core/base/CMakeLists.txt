hipnav_add_module(NAME base
  SOURCES log.cpp file_io.cpp json_reader.cpp csv.cpp tcp.cpp user_dirs.cpp version.cpp
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)
set_property(SOURCE version.cpp APPEND PROPERTY COMPILE_DEFINITIONS HIPNAV_VERSION="${PROJECT_VERSION}")
