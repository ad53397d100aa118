# Depth cameras through OpenNI2 (Debian's libopenni2-dev 2.2), and the simulator's camera as an OpenNI2 device.
#
# libOpenNI2 loads drivers only from <the folder of libOpenNI2.so.0 as the loader found it>/OpenNI2/Drivers
# (docs/notes/openni2-driver.md). The build makes such a folder of its own, build/openni2/: a link to the system
# library, the simulator's driver beside links to the system's drivers (files, PrimeSense/Asus/Orbbec cameras).
# Every program linking hipnav::openni2 finds libOpenNI2.so.0 there first through its RUNPATH, and since it needs
# the library itself, the copy PCL asks for later is the same one (the loader matches the soname).
find_path(OPENNI2_INCLUDE_DIR OpenNI.h PATH_SUFFIXES openni2 REQUIRED)
find_library(OPENNI2_LIBRARY NAMES OpenNI2 REQUIRED)
get_filename_component(openni2_real "${OPENNI2_LIBRARY}" REALPATH)
get_filename_component(openni2_system_dir "${openni2_real}" DIRECTORY)
set(HIPNAV_OPENNI2_DIR "${CMAKE_BINARY_DIR}/openni2" CACHE INTERNAL "The private OpenNI2 folder")
set(openni2_drivers "${HIPNAV_OPENNI2_DIR}/OpenNI2/Drivers")
file(MAKE_DIRECTORY "${openni2_drivers}")
file(CREATE_LINK "${openni2_real}" "${HIPNAV_OPENNI2_DIR}/libOpenNI2.so.0" SYMBOLIC)
# The system's drivers but DummyDevice (a test device that would answer every URI it is asked).
foreach(driver OniFile PS1080 PSLink)
  set(system_driver "${openni2_system_dir}/OpenNI2/Drivers/lib${driver}.so.0")
  if(EXISTS "${system_driver}")
    file(CREATE_LINK "${system_driver}" "${openni2_drivers}/lib${driver}.so.0" SYMBOLIC)
  endif()
endforeach()
add_library(hipnav_openni2_runtime SHARED IMPORTED GLOBAL)
set_target_properties(hipnav_openni2_runtime PROPERTIES
  IMPORTED_LOCATION "${HIPNAV_OPENNI2_DIR}/libOpenNI2.so.0"
  IMPORTED_SONAME libOpenNI2.so.0
  INTERFACE_INCLUDE_DIRECTORIES "${OPENNI2_INCLUDE_DIR}")

# The cameras the driver plugin serves (no OpenNI2 types: the simulator's, a recording's) and the plugin itself,
# libHipnavSim.so.0 in the private folder.
hipnav_add_module(NAME openni2_cameras
  SOURCES sim_driver/virtual_camera.cpp sim_driver/sim_camera.cpp sim_driver/recording_camera.cpp
  PUBLIC_DEPS hipnav::base hipnav::session
  PRIVATE_DEPS hipnav::sim ${CMAKE_DL_LIBS})
# Installed, the plugin finds the resources relative to itself (a relocated install keeps working).
set(HIPNAV_OPENNI2_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/hipnav/openni2")
file(RELATIVE_PATH resources_from_driver "${CMAKE_INSTALL_PREFIX}/${HIPNAV_OPENNI2_INSTALL_DIR}/OpenNI2/Drivers"
     "${CMAKE_INSTALL_FULL_DATADIR}/hipnav/resources")
set_property(SOURCE sim_driver/sim_camera.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  HIPNAV_SOURCE_DIR="${HIPNAV_SOURCE_DIR}" HIPNAV_BINARY_DIR="${CMAKE_BINARY_DIR}"
  HIPNAV_RESOURCES_FROM_DRIVER="${resources_from_driver}")
add_library(hipnav_openni2_sim_driver MODULE sim_driver/driver.cpp)
target_include_directories(hipnav_openni2_sim_driver PRIVATE "${OPENNI2_INCLUDE_DIR}" "${HIPNAV_SOURCE_DIR}/core")
target_link_libraries(hipnav_openni2_sim_driver PRIVATE hipnav::openni2_cameras)
target_compile_options(hipnav_openni2_sim_driver PRIVATE ${HIPNAV_WARNINGS} -Wno-unused-parameter)
# Only the 33 entry points libOpenNI2 looks up are exported: the simulator inside stays the plugin's own, apart from
# the one in the program that loads it.
target_link_options(hipnav_openni2_sim_driver PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/sim_driver/exports.map")
# Every symbol resolved at link time, as libOpenNI2's RTLD_NOW needs; not with sanitizers, whose runtime the
# program that loads the plugin carries.
if(NOT CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  target_link_options(hipnav_openni2_sim_driver PRIVATE -Wl,--no-undefined)
endif()
set_target_properties(hipnav_openni2_sim_driver PROPERTIES
  OUTPUT_NAME HipnavSim PREFIX lib SUFFIX .so.0
  LIBRARY_OUTPUT_DIRECTORY "${openni2_drivers}"
  LINK_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/sim_driver/exports.map")

# The application side: Openni2Source, the library's set-up, recordings.
hipnav_add_module(NAME openni2
  SOURCES openni2_library.cpp source.cpp oni_file.cpp
  PUBLIC_DEPS hipnav::sensors hipnav::geometry hipnav::base hipnav_openni2_runtime
  PRIVATE_DEPS hipnav::openni2_cameras hipnav::session nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
# Whatever links the camera path can open the simulator's camera: the driver is built first.
add_dependencies(hipnav_openni2 hipnav_openni2_sim_driver)

# Installed: the same private folder under <prefix>/<libdir>/hipnav/openni2, which the programs' RUNPATH names
# relative to themselves.
install(TARGETS hipnav_openni2_sim_driver LIBRARY DESTINATION "${HIPNAV_OPENNI2_INSTALL_DIR}/OpenNI2/Drivers")
set(openni2_links "libOpenNI2.so.0=${openni2_real}")
foreach(driver OniFile PS1080 PSLink)
  if(EXISTS "${openni2_system_dir}/OpenNI2/Drivers/lib${driver}.so.0")
    list(APPEND openni2_links "OpenNI2/Drivers/lib${driver}.so.0=${openni2_system_dir}/OpenNI2/Drivers/lib${driver}.so.0")
  endif()
endforeach()
# Relative links where the link and the system file share a top-level folder (a package in /usr: Debian's policy),
# absolute otherwise (an install elsewhere may be moved).
install(CODE "
  foreach(link ${openni2_links})
    string(REPLACE \"=\" \";\" parts \"\${link}\")
    list(GET parts 0 name)
    list(GET parts 1 target)
    set(final \"\${CMAKE_INSTALL_PREFIX}/${HIPNAV_OPENNI2_INSTALL_DIR}/\${name}\")
    get_filename_component(final_folder \"\${final}\" DIRECTORY)
    string(REGEX MATCH \"^/[^/]+\" final_top \"\${final}\")
    string(REGEX MATCH \"^/[^/]+\" target_top \"\${target}\")
    set(points_to \"\${target}\")
    if(final_top STREQUAL target_top)
      file(RELATIVE_PATH points_to \"\${final_folder}\" \"\${target}\")
    endif()
    set(at \"\$ENV{DESTDIR}\${final}\")
    get_filename_component(folder \"\${at}\" DIRECTORY)
    file(MAKE_DIRECTORY \"\${folder}\")
    file(CREATE_LINK \"\${points_to}\" \"\${at}\" SYMBOLIC)
  endforeach()")
set(HIPNAV_OPENNI2_INSTALL_RPATH "$ORIGIN/../${HIPNAV_OPENNI2_INSTALL_DIR}" CACHE INTERNAL "RUNPATH of installed programs linking hipnav::openni2")
