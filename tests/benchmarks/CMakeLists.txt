# Google Benchmark programs: run with `make bench`; never part of the test run's pass/fail.
function(hipnav_add_benchmark name)
  add_executable(${name}_bench ${name}_bench.cpp)
  target_link_libraries(${name}_bench PRIVATE ${ARGN} benchmark::benchmark)
  target_include_directories(${name}_bench PRIVATE "${HIPNAV_SOURCE_DIR}/tests")
endfunction()

hipnav_add_benchmark(geometry hipnav::geometry)
hipnav_add_benchmark(recording hipnav::session)
hipnav_add_benchmark(sim hipnav::sim)
target_compile_definitions(sim_bench PRIVATE HIPNAV_SOURCE_DIR="${HIPNAV_SOURCE_DIR}")
# OpenCV's blob detectors as the baselines of our IR pipeline (benchmark only).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc features2d)
hipnav_add_benchmark(ir hipnav::ir_tracking hipnav::sim opencv_core opencv_imgproc opencv_features2d)
target_include_directories(ir_bench PRIVATE ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(ir_bench PRIVATE HIPNAV_SOURCE_DIR="${HIPNAV_SOURCE_DIR}")
# VTK's readers as the baseline for our own (benchmark only: core never links IOGeometry).
find_package(VTK 9 REQUIRED COMPONENTS IOGeometry IOPLY)
hipnav_add_benchmark(mesh_io hipnav::model VTK::IOGeometry VTK::IOPLY VTK::CommonDataModel)
target_compile_definitions(mesh_io_bench PRIVATE HIPNAV_SOURCE_DIR="${HIPNAV_SOURCE_DIR}")
hipnav_add_benchmark(fiducial hipnav::fiducial_tracking hipnav::sim)
target_compile_definitions(fiducial_bench PRIVATE HIPNAV_SOURCE_DIR="${HIPNAV_SOURCE_DIR}")
hipnav_add_benchmark(guidance hipnav::guidance)
