# hipnav_core: no Qt, no VTK rendering. One folder = one library target.
add_subdirectory(base)
add_subdirectory(geometry)
add_subdirectory(model)
add_subdirectory(plan)
add_subdirectory(sensors)
add_subdirectory(session)
add_subdirectory(sim)
add_subdirectory(tracking)
add_subdirectory(guidance)
add_subdirectory(registration)
add_subdirectory(navigation)
add_subdirectory(evaluation)
add_subdirectory(streaming)

add_library(hipnav_core INTERFACE)
add_library(hipnav::core ALIAS hipnav_core)
target_link_libraries(hipnav_core INTERFACE hipnav::base hipnav::geometry hipnav::model hipnav::plan
  hipnav::sensors hipnav::session hipnav::sim hipnav::ir_tracking hipnav::fiducial_tracking hipnav::guidance hipnav::registration hipnav::navigation hipnav::evaluation hipnav::streaming)
