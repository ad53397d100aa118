hipnav_add_module(NAME session
  SOURCES frame_codec.cpp image_coding.cpp recording_writer.cpp recording_reader.cpp replay_source.cpp export.cpp
          session_recorder.cpp
  PUBLIC_DEPS hipnav::sensors hipnav::base
  PRIVATE_DEPS zstd::libzstd_shared nlohmann_json::nlohmann_json Boost::headers
    opencv_core opencv_imgcodecs opencv_imgproc)
target_include_directories(hipnav_session PRIVATE ${OpenCV_INCLUDE_DIRS})
