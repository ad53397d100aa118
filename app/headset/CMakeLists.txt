add_executable(hipnav-headset main.cpp)
target_link_libraries(hipnav-headset PRIVATE hipnav::streaming CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(hipnav-headset PRIVATE ${HIPNAV_WARNINGS})
