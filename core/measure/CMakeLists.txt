# measure: anthropometric measurements of a body (seed: scape-shape-and-pose-from-images §6.3), and
# a fitted sequence's posture-invariant shape (seed: posture-invariant-shape-analysis §3.4).
scape_add_library(NAME scape_measure
  SRCS measurements.cc sequence_shape.cc shape_controls.cc
  PUBLIC_LINK_LIBS scape_body scape_analysis
  PRIVATE_LINK_LIBS opencv_imgproc)
