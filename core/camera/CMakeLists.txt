# camera: the calibrated camera and rig, rig transforms and ring rigs, rig files.
scape_add_library(NAME scape_camera
  SRCS camera.cc rig_io.cc rig_transforms.cc
  PUBLIC_LINK_LIBS scape_geometry opencv_core
  PRIVATE_LINK_LIBS opencv_calib3d nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
