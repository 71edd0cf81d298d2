# analysis: posture-invariant shape analysis (seed: posture-invariant-shape-analysis): local
# coordinates, geodesic scale, reconstruction, shape spaces and their quality.
scape_add_library(NAME scape_analysis
  SRCS geodesic.cc local_coordinates.cc reconstruct.cc shape_analysis.cc shape_space.cc
  PUBLIC_LINK_LIBS scape_geometry
  PRIVATE_LINK_LIBS Ceres::ceres)
