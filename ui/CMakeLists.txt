# ui/: the only code that includes Qt or VTK rendering.
#   hipnav_ui_scene  VTK scenes without Qt: the workstation's 3-D scene and the reference headset's window
#   hipnav_ui        the Qt workstation window; it observes core through navigation::LiveSession snapshots read on
#                    a GUI timer
find_package(VTK 9 REQUIRED COMPONENTS GUISupportQt RenderingCore RenderingOpenGL2 InteractionStyle RenderingFreeType
  RenderingAnnotation IOImage FiltersSources FiltersGeneral FiltersCore)

add_library(hipnav_ui_scene STATIC scene/vtk_mesh.cpp scene/navigation_scene.cpp headset/headset_viewer.cpp)
add_library(hipnav::ui_scene ALIAS hipnav_ui_scene)
target_include_directories(hipnav_ui_scene PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(hipnav_ui_scene
  PUBLIC hipnav::guidance hipnav::plan hipnav::model hipnav::streaming
    VTK::RenderingCore VTK::RenderingOpenGL2 VTK::InteractionStyle VTK::RenderingFreeType VTK::IOImage
    VTK::FiltersSources VTK::FiltersGeneral VTK::FiltersCore)
target_compile_options(hipnav_ui_scene PRIVATE ${HIPNAV_WARNINGS})
vtk_module_autoinit(TARGETS hipnav_ui_scene MODULES VTK::RenderingOpenGL2 VTK::InteractionStyle VTK::RenderingFreeType)

if(HIPNAV_BUILD_UI)
  find_package(Qt5 5.15 REQUIRED COMPONENTS Widgets Concurrent)
  add_library(hipnav_ui STATIC
    widgets/bullseye_widget.cpp widgets/strip_chart.cpp widgets/depth_image_widget.cpp
    views/plan_document.cpp views/planning_view.cpp views/monitoring_view.cpp views/review_view.cpp
    main_window.cpp)
  add_library(hipnav::ui ALIAS hipnav_ui)
  set_target_properties(hipnav_ui PROPERTIES AUTOMOC ON)
  target_include_directories(hipnav_ui PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
  target_link_libraries(hipnav_ui
    PUBLIC hipnav::ui_scene hipnav::setup hipnav::navigation hipnav::evaluation Qt5::Widgets VTK::GUISupportQt VTK::RenderingAnnotation
    PRIVATE hipnav::sim hipnav::session Qt5::Concurrent)
  target_compile_options(hipnav_ui PRIVATE ${HIPNAV_WARNINGS})
  vtk_module_autoinit(TARGETS hipnav_ui MODULES VTK::RenderingOpenGL2 VTK::InteractionStyle VTK::RenderingFreeType)
endif()
