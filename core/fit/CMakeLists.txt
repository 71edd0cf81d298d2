# fit: hypotheses, the annealed search, the local fit on the outlines, one frame, kinematic jumps, sequences, registration in 3D.
scape_add_library(NAME scape_fit
  SRCS annealed_search.cc body_fitter.cc contour_fit.cc hypothesis_evaluator.cc
       kinematic_jumps.cc mesh_registration.cc parameter_layout.cc sequence_fitter.cc
  PUBLIC_LINK_LIBS scape_body scape_raster scape_silhouette scape_measure
  PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json)
