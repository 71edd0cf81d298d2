# geometry: triangle meshes, their IO, adjacency, Laplacian, polygonizing, remeshing, level of
# detail, previews; rigid transforms (rigid3.h, header only).
scape_add_library(NAME scape_geometry
  SRCS implicit_mesh.cc level_of_detail.cc mesh_io.cc mesh_ops.cc mesh_preview.cc primitives.cc
       remesh.cc
  PUBLIC_LINK_LIBS scape_util Eigen3::Eigen opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc opencv_imgcodecs)
