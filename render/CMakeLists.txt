# render: the OSMesa implementation of core's SilhouetteRenderer. Depends on core and OSMesa only.
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
add_library(scape_render osmesa_renderer.cc)
target_link_libraries(scape_render PUBLIC scape_core PRIVATE ${OSMESA_LIBRARY} Threads::Threads)
