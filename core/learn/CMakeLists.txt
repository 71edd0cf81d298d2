# learn: a SCAPE model learned from a body database, with its held-out report.
scape_add_library(NAME scape_learn
  SRCS scape_learner.cc
  PUBLIC_LINK_LIBS scape_databases scape_body)
