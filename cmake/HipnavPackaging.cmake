# Install rules (GNU layout) and the Debian package (make package: CPack's DEB generator).
#   <prefix>/bin/{hipnav,hipnav-cli,hipnav-headset}
#   <prefix>/share/hipnav/{resources,plans}        found by setup/data_dirs.cpp from <prefix>/bin
#   <prefix>/share/applications/hipnav.desktop, share/icons/hicolor/scalable/apps/hipnav.svg
#   <prefix>/share/man/man1/*.1.gz                  made by help2man from each program's --help
#   <prefix>/share/doc/hipnav/{copyright,README.md,*.md}

set(hipnav_share "${CMAKE_INSTALL_DATADIR}/hipnav")
install(DIRECTORY "${HIPNAV_SOURCE_DIR}/resources/" DESTINATION "${hipnav_share}/resources")
install(DIRECTORY "${HIPNAV_SOURCE_DIR}/plans/" DESTINATION "${hipnav_share}/plans")
install(FILES "${HIPNAV_SOURCE_DIR}/packaging/hipnav.desktop" DESTINATION "${CMAKE_INSTALL_DATADIR}/applications")
install(FILES "${HIPNAV_SOURCE_DIR}/packaging/hipnav.svg" DESTINATION "${CMAKE_INSTALL_DATADIR}/icons/hicolor/scalable/apps")
install(FILES "${HIPNAV_SOURCE_DIR}/packaging/copyright" "${HIPNAV_SOURCE_DIR}/README.md"
        DESTINATION "${CMAKE_INSTALL_DOCDIR}")
install(DIRECTORY "${HIPNAV_SOURCE_DIR}/docs/" DESTINATION "${CMAKE_INSTALL_DOCDIR}" FILES_MATCHING PATTERN "*.md" PATTERN "*.png" PATTERN "*.jpg" PATTERN "notes" EXCLUDE)

# The package's changelog, compressed as Debian policy wants it (gzip -9n: no name or time stamp inside).
set(hipnav_changelog "${CMAKE_BINARY_DIR}/packaging/changelog.gz")
add_custom_command(OUTPUT "${hipnav_changelog}"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${CMAKE_BINARY_DIR}/packaging"
  COMMAND sh -c "gzip -9n < '${HIPNAV_SOURCE_DIR}/packaging/changelog' > '${hipnav_changelog}'"
  DEPENDS "${HIPNAV_SOURCE_DIR}/packaging/changelog" VERBATIM)
add_custom_target(package_changelog ALL DEPENDS "${hipnav_changelog}")
install(FILES "${hipnav_changelog}" DESTINATION "${CMAKE_INSTALL_DOCDIR}")

# Man pages from --help (help2man; the window's parser runs on Qt's offscreen platform, no display needed).
find_program(HIPNAV_HELP2MAN help2man)
set(hipnav_programs hipnav-cli hipnav-headset)
if(TARGET hipnav)
  list(APPEND hipnav_programs hipnav)
endif()
set(hipnav_man_hipnav "the navigation workstation window: planning, live monitoring and review")
set(hipnav_man_hipnav-cli "the navigation workstation on the command line: simulate, record, track, navigate, serve, review")
set(hipnav_man_hipnav-headset "the reference headset client of hipnav-cli serve")
if(HIPNAV_HELP2MAN)
  set(man_pages)
  foreach(program IN LISTS hipnav_programs)
    set(page "${CMAKE_BINARY_DIR}/man/${program}.1")
    add_custom_command(OUTPUT "${page}.gz"
      COMMAND "${CMAKE_COMMAND}" -E make_directory "${CMAKE_BINARY_DIR}/man"
      COMMAND "${CMAKE_COMMAND}" -E env QT_QPA_PLATFORM=offscreen "${HIPNAV_HELP2MAN}" --no-info --section=1
              "--name=${hipnav_man_${program}}" "--include=${HIPNAV_SOURCE_DIR}/packaging/man/common.h2m"
              "--output=${page}" "$<TARGET_FILE:${program}>"
      COMMAND gzip -9nf "${page}"
      DEPENDS ${program} "${HIPNAV_SOURCE_DIR}/packaging/man/common.h2m"
      COMMENT "help2man: ${program}.1"
      VERBATIM)
    list(APPEND man_pages "${page}.gz")
  endforeach()
  add_custom_target(man_pages ALL DEPENDS ${man_pages})
  install(FILES ${man_pages} DESTINATION "${CMAKE_INSTALL_MANDIR}/man1")
else()
  message(WARNING "help2man not found (scripts/install-deps.sh installs it): no man pages in the install or the package")
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME hipnav)
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_VENDOR "the hipnav developers")
set(CPACK_PACKAGE_CONTACT "the hipnav developers <hipnav@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "navigation workstation for AR-guided hip resurfacing")
# The long description (the synopsis is the summary above); CPack indents it as the control file wants.
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "Loads a femur model and a pre-operative plan, tracks the patient and
the drill (IR marker targets, markerless depth-camera registration, AprilTag
markers), shows the guidance arrow, streams it to an AR headset (OpenIGTLink,
hl2ss), records the session and reviews the drilled holes against the plan.
Includes a simulated operating room for demonstration and testing.")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_GENERATE_SHLIBS OFF)
set(CPACK_STRIP_FILES ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
# The package is what the install rules above put in place: not the tests, benchmarks or static libraries.
include(CPack)
