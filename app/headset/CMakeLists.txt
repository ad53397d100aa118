# The reference headset client; its window is ui/headset (VTK rendering stays in ui/).
add_executable(hipnav-headset main.cpp)
target_link_libraries(hipnav-headset PRIVATE hipnav::ui_scene hipnav::streaming CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(hipnav-headset PRIVATE ${HIPNAV_WARNINGS})
vtk_module_autoinit(TARGETS hipnav-headset MODULES VTK::RenderingOpenGL2 VTK::InteractionStyle VTK::RenderingFreeType)
install(TARGETS hipnav-headset RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
