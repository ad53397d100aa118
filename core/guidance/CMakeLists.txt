hipnav_add_module(NAME guidance
  SOURCES guidance.cpp workflow.cpp
  PUBLIC_DEPS hipnav::geometry hipnav::plan)
