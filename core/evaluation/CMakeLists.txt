hipnav_add_module(NAME evaluation
  SOURCES statistics.cpp
  PUBLIC_DEPS hipnav::base
  PRIVATE_DEPS Boost::headers)
