hipnav_add_module(NAME base
  SOURCES log.cpp file_io.cpp json_reader.cpp csv.cpp tcp.cpp
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)
