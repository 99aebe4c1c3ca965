# libqcar-participant: the C API for a participant of one's own
# (include/qcar/participant.h, docs/participant-library.md), a shared
# library over the same generic node qcar's own participants run
# (dds/component_node.hpp). It exports the C API alone (qcar-participant.map).
add_library(qcar_participant SHARED participant.cpp callback_bindings.cpp config.cpp)
# The version is the header's (QCAR_PARTICIPANT_VERSION_MAJOR/MINOR): the
# SONAME, the pkg-config file and qcar_participant_version() agree.
file(STRINGS include/qcar/participant.h QCAR_PARTICIPANT_VERSION_LINES
     REGEX "^#define QCAR_PARTICIPANT_VERSION_(MAJOR|MINOR) [0-9]+$")
string(REGEX REPLACE ".*MAJOR ([0-9]+).*" "\\1" QCAR_PARTICIPANT_MAJOR "${QCAR_PARTICIPANT_VERSION_LINES}")
string(REGEX REPLACE ".*MINOR ([0-9]+).*" "\\1" QCAR_PARTICIPANT_MINOR "${QCAR_PARTICIPANT_VERSION_LINES}")
set(QCAR_PARTICIPANT_VERSION ${QCAR_PARTICIPANT_MAJOR}.${QCAR_PARTICIPANT_MINOR}.0)
set_target_properties(qcar_participant PROPERTIES
  OUTPUT_NAME qcar-participant
  VERSION ${QCAR_PARTICIPANT_VERSION}
  SOVERSION ${QCAR_PARTICIPANT_MAJOR}
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib
  C_VISIBILITY_PRESET hidden
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/qcar-participant.map)
target_include_directories(qcar_participant PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(qcar_participant PRIVATE qcar_dds qcar_warnings)
# --no-undefined: everything it needs is linked in. Not under the
# sanitizers, whose runtime only the executables carry.
target_link_options(qcar_participant PRIVATE
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/qcar-participant.map
  $<$<NOT:$<BOOL:${QCAR_SANITIZE}>>:-Wl,--no-undefined>)
add_library(qcar::participant ALIAS qcar_participant)
# What it links in statically goes into a shared object. Without semantic
# interposition the PIC code inlines as the executables' does.
foreach(linked_in qcar_dds qcar_common qcar_idl)
  set_target_properties(${linked_in} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${linked_in} PRIVATE $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-fno-semantic-interposition>)
endforeach()
target_compile_options(qcar_participant PRIVATE -fno-semantic-interposition)

# The Python module (ctypes): the build tree's copy loads this build's
# library; the package's loads the installed one through the loader.
set(QCAR_PARTICIPANT_LIBRARY_FILE ${PROJECT_BINARY_DIR}/lib/libqcar-participant.so.${QCAR_PARTICIPANT_MAJOR})
set(QCAR_PARTICIPANT_LIBDIR_FROM_MODULE "")
configure_file(python/qcar_participant.py.in ${PROJECT_BINARY_DIR}/python/qcar_participant.py @ONLY)
set(QCAR_PARTICIPANT_LIBRARY_FILE "")
# Installed under PREFIX/lib/python3/dist-packages, the module also looks
# in PREFIX/${CMAKE_INSTALL_LIBDIR}, so that any --prefix works without LD_LIBRARY_PATH.
set(QCAR_PARTICIPANT_LIBDIR_FROM_MODULE ../../../${CMAKE_INSTALL_LIBDIR})
configure_file(python/qcar_participant.py.in ${PROJECT_BINARY_DIR}/python-install/qcar_participant.py @ONLY)
set(QCAR_PARTICIPANT_LIBDIR_FROM_MODULE "")

# Packaged: the library in qcar (runtime) with the Python module, the
# header, the namelink, find_package(qcar)'s qcar::participant and the
# pkg-config file in qcar-dev.
set_target_properties(qcar_participant PROPERTIES EXPORT_NAME participant)
install(TARGETS qcar_participant EXPORT qcarTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime NAMELINK_COMPONENT dev)
install(FILES include/qcar/participant.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/qcar COMPONENT dev)
install(FILES ${PROJECT_BINARY_DIR}/python-install/qcar_participant.py
        DESTINATION lib/python3/dist-packages COMPONENT runtime)
# Two pkg-config files: the installed one finds the prefix from where it
# lies (any --prefix); the build tree's (PKG_CONFIG_PATH=build/lib/pkgconfig)
# names this build's library and the source tree's header.
file(RELATIVE_PATH QCAR_PC_TO_PREFIX /${CMAKE_INSTALL_LIBDIR}/pkgconfig /)
set(QCAR_PC_PREFIX "\${pcfiledir}/${QCAR_PC_TO_PREFIX}")
set(QCAR_PC_LIBDIR "\${prefix}/${CMAKE_INSTALL_LIBDIR}")
set(QCAR_PC_INCLUDEDIR "\${prefix}/${CMAKE_INSTALL_INCLUDEDIR}")
configure_file(qcar-participant.pc.in ${PROJECT_BINARY_DIR}/pkgconfig-install/qcar-participant.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/pkgconfig-install/qcar-participant.pc
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)
set(QCAR_PC_PREFIX ${PROJECT_BINARY_DIR})
set(QCAR_PC_LIBDIR ${PROJECT_BINARY_DIR}/lib)
set(QCAR_PC_INCLUDEDIR ${CMAKE_CURRENT_SOURCE_DIR}/include)
configure_file(qcar-participant.pc.in ${PROJECT_BINARY_DIR}/lib/pkgconfig/qcar-participant.pc @ONLY)
