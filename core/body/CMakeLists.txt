# body: the kinematic tree, the human skeleton and its human-specific knowledge, the SCAPE model and
# synthesis, skeleton motion files (BVH).
scape_add_library(NAME scape_body
  SRCS bvh.cc human_skeleton.cc rotation.cc scape_model.cc skeleton.cc synthesizer.cc
  PUBLIC_LINK_LIBS scape_geometry
  PRIVATE_LINK_LIBS ${METIS_LIBRARY})
