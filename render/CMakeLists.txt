# render: the OSMesa implementation of core/raster's SilhouetteRenderer and the renderers by name.
# Depends on raster and OSMesa.
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
add_library(scape_render osmesa_renderer.cc renderer_factory.cc)
target_include_directories(scape_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scape_render PUBLIC scape_raster PRIVATE ${OSMESA_LIBRARY} Threads::Threads)
set_property(GLOBAL APPEND PROPERTY SCAPE_LIBRARIES scape_render)
