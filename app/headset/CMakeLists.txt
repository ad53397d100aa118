# The reference headset client; its window uses VTK rendering (allowed in app/, never in core/).
find_package(VTK 9 REQUIRED COMPONENTS RenderingCore RenderingOpenGL2 InteractionStyle RenderingFreeType IOImage FiltersSources FiltersGeneral)
add_executable(hipnav-headset main.cpp viewer.cpp)
target_link_libraries(hipnav-headset PRIVATE hipnav::streaming CLI11::CLI11 nlohmann_json::nlohmann_json
  VTK::RenderingCore VTK::RenderingOpenGL2 VTK::InteractionStyle VTK::RenderingFreeType VTK::IOImage VTK::FiltersSources VTK::FiltersGeneral)
target_compile_options(hipnav-headset PRIVATE ${HIPNAV_WARNINGS})
vtk_module_autoinit(TARGETS hipnav-headset MODULES VTK::RenderingOpenGL2 VTK::InteractionStyle VTK::RenderingFreeType)
