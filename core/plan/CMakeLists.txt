hipnav_add_module(NAME plan
  SOURCES plan_io.cpp femur_anatomy.cpp plan_proposal.cpp
  PUBLIC_DEPS hipnav::model hipnav::geometry hipnav::base)
