hipnav_add_test(NAME guidance SOURCES guidance_test.cpp workflow_test.cpp frame_chain_test.cpp
  DEPS hipnav::guidance hipnav::sim hipnav::fiducial_tracking hipnav::navigation)
