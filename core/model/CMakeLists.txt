# STL, PLY and OBJ are read by our own parsers (fuzzed; VTK's PLY reader crashes on truncated files and its
# STL/OBJ module drags in RenderingCore). VTP goes through VTK's XML reader. VTK stays private to this module.
hipnav_add_module(NAME model
  SOURCES ir_target.cpp marker.cpp primitives.cpp mesh_analysis.cpp mesh_slice.cpp mesh_io.cpp stl_format.cpp ply_format.cpp obj_format.cpp vtp_format.cpp
          surface_locator.cpp vtk_bridge.cpp
  PUBLIC_DEPS hipnav::geometry hipnav::base Eigen3::Eigen
  PRIVATE_DEPS VTK::CommonCore VTK::CommonDataModel VTK::IOXML)
