hipnav_add_test(NAME streaming SOURCES igtl_codec_test.cpp datagram_test.cpp server_test.cpp
  DEPS hipnav::streaming hipnav::model)
