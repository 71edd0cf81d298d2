# databases: body databases on disk, the procedural generator, the MakeHuman importer, the tube
# test model.
scape_add_library(NAME scape_databases
  SRCS database.cc makehuman.cc makehuman_files.cc makehuman_poses.cc makehuman_rig.cc
       makehuman_subjects.cc procedural_body.cc tube_model.cc
  PUBLIC_LINK_LIBS scape_body
  PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json)
