hipnav_add_module(NAME evaluation
  SOURCES statistics.cpp trial_errors.cpp
  PUBLIC_DEPS hipnav::base hipnav::geometry hipnav::plan
  PRIVATE_DEPS hipnav::guidance Boost::headers)
