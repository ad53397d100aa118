hipnav_add_module(NAME evaluation
  SOURCES statistics.cpp trial_errors.cpp measurements.cpp study_database.cpp
  PUBLIC_DEPS hipnav::base hipnav::geometry hipnav::plan
  PRIVATE_DEPS hipnav::guidance Boost::headers SQLite::SQLite3)
