# silhouette: mask decoding, background subtraction, Chamfer maps, the likelihood (seed Eq. 5),
# overlays.
scape_add_library(NAME scape_silhouette
  SRCS silhouette.cc
  PUBLIC_LINK_LIBS scape_camera opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc opencv_imgcodecs)
