# raster: the silhouette renderer interface and the CPU rasterizer.
scape_add_library(NAME scape_raster
  SRCS silhouette_renderer.cc cpu_rasterizer.cc
  PUBLIC_LINK_LIBS scape_camera opencv_core)
