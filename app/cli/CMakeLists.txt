add_executable(hipnav-cli main.cpp paths.cpp plan_commands.cpp model_commands.cpp demo_command.cpp rec_commands.cpp sim_command.cpp ir_commands.cpp calibrate_commands.cpp navigate_commands.cpp review_commands.cpp register_commands.cpp serve_command.cpp hl2ss_commands.cpp openni2_commands.cpp)
target_link_libraries(hipnav-cli PRIVATE hipnav::core hipnav::openni2 CLI11::CLI11)
target_compile_options(hipnav-cli PRIVATE ${HIPNAV_WARNINGS})
set_target_properties(hipnav-cli PROPERTIES INSTALL_RPATH "${HIPNAV_OPENNI2_INSTALL_RPATH}")  # the private OpenNI2 folder
install(TARGETS hipnav-cli RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
