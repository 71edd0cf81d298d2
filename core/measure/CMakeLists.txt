# measure: anthropometric measurements of a body (seed: scape-shape-and-pose-from-images §6.3).
scape_add_library(NAME scape_measure
  SRCS measurements.cc
  PUBLIC_LINK_LIBS scape_body
  PRIVATE_LINK_LIBS opencv_imgproc)
