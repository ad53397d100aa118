# The installed programs, run with the checkout hidden (install_test.sh), and the Debian package (package_test.sh).
# Both skip (77) where mount namespaces are not allowed.
foreach(name install package)
  add_test(NAME install/${name} COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/${name}_test.sh" "${CMAKE_BINARY_DIR}" "${HIPNAV_SOURCE_DIR}")
  set_tests_properties(install/${name} PROPERTIES LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 600)
endforeach()
