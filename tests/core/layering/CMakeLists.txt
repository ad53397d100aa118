# core must build and run without Qt and VTK rendering (DESIGN.md): checked on the linked binaries and the headers.
add_test(NAME layering/core_has_no_gui_dependencies
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_core_layering.sh ${HIPNAV_SOURCE_DIR}
          $<TARGET_FILE:hipnav-cli> $<TARGET_FILE:base_test> $<TARGET_FILE:geometry_test>
          $<TARGET_FILE:model_test> $<TARGET_FILE:plan_test>
          $<TARGET_FILE:streaming_test>)
set_tests_properties(layering/core_has_no_gui_dependencies PROPERTIES LABELS unit)

# The same rule at configure time, on the direct link libraries of every core module.
get_property(core_modules GLOBAL PROPERTY HIPNAV_CORE_MODULES)
foreach(module IN LISTS core_modules)
  get_target_property(libs ${module} LINK_LIBRARIES)
  foreach(lib IN LISTS libs)
    if(lib MATCHES "^(Qt[56]::|VTK::(Rendering|GUISupport|Interaction|Views))")
      message(FATAL_ERROR "core module ${module} links ${lib}: Qt and VTK rendering belong in ui/")
    endif()
  endforeach()
endforeach()
