hipnav_add_test(NAME registration SOURCES grid_icp_test.cpp tracker_test.cpp cloud_icp_test.cpp anchor_chain_test.cpp
  DEPS hipnav::registration hipnav::sim hipnav::plan)
