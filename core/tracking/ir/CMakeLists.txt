hipnav_add_module(NAME ir_tracking
  SOURCES blobs.cpp sphere_centres.cpp target_fit.cpp sphere_visibility.cpp tof_tracker.cpp stereo_tracker.cpp ir_evaluation.cpp
  PUBLIC_DEPS hipnav::sensors hipnav::model hipnav::geometry hipnav::base)
