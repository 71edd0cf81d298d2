# register: non-rigid registration of a mesh onto a scan (a mesh or a point cloud with normals), its
# closest-point index (nanoflann), and real scans brought into a model's template correspondence.
find_package(nanoflann REQUIRED)
scape_add_library(NAME scape_register
  SRCS consensus_registration.cc hole_filling.cc nonrigid_registration.cc scan_registration.cc
       surface_index.cc
  PUBLIC_LINK_LIBS scape_geometry scape_body scape_fit Eigen3::Eigen
  PRIVATE_LINK_LIBS nanoflann::nanoflann nlohmann_json::nlohmann_json)
