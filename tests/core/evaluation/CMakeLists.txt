hipnav_add_test(NAME evaluation SOURCES statistics_test.cpp trial_errors_test.cpp measurements_test.cpp study_database_test.cpp
  report_test.cpp
  DEPS hipnav::evaluation hipnav::guidance SQLite::SQLite3 PkgConfig::Cairo)
