# Real devices through the protocols labs use; each folder one protocol, no Qt or VTK.
add_subdirectory(hl2ss)
add_subdirectory(openni2)
