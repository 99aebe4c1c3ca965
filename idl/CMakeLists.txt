idlc_generate(TARGET qcar_idl_generated FILES qcar.idl)

# The generated .c is C99 and is recompiled into every consumer of the
# INTERFACE target; compile it once here instead.
add_library(qcar_idl STATIC ${CMAKE_CURRENT_SOURCE_DIR}/idl_anchor.c)
target_link_libraries(qcar_idl PRIVATE $<BUILD_INTERFACE:qcar_idl_generated> PUBLIC CycloneDDS::ddsc)
target_include_directories(qcar_idl PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>
                                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/qcar>)
