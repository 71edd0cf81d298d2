# synth: what synthetic captures are made with: silhouette noise, motions, placement.
scape_add_library(NAME scape_synth
  SRCS motion.cc noise.cc
  PUBLIC_LINK_LIBS scape_body scape_camera opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc)
