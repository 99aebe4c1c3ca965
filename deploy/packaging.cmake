# CPack: two Debian packages for Debian 12 (bookworm), built with
#   cmake --build build --target package     (or: cd build && cpack -G DEB)
# qcar      the programs, the scenarios, the DDS configurations, the docs;
#           its library dependencies come from dpkg-shlibdeps.
# qcar-dev  the component libraries, the IDL types, find_package(qcar) and
#           the example sources, with the -dev packages they need.
# tests/integration/deb_package.sh builds, checks and installs them.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME qcar)
set(CPACK_PACKAGE_VENDOR "qcar")
set(CPACK_PACKAGE_CONTACT "qcar maintainers <qcar@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "DDS co-simulation of delayed active suspension control")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime dev)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)

set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME qcar)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
# qcar paper draws its figures with these.
set(CPACK_DEBIAN_RUNTIME_PACKAGE_RECOMMENDS "python3, python3-matplotlib, python3-numpy")
set(CPACK_COMPONENT_RUNTIME_DESCRIPTION
    "Quarter-car plant, transport-delay actuator and DBC/SFC controller as processes over Cyclone DDS, held in lockstep by the qcar orchestrator.")

set(CPACK_DEBIAN_DEV_PACKAGE_NAME qcar-dev)
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
    "qcar (= ${PROJECT_VERSION}), cyclonedds-dev, libeigen3-dev (>= 3.4), libsundials-dev (>= 6), libtomlplusplus-dev")
set(CPACK_COMPONENT_DEV_DESCRIPTION
    "qcar's DDS-free component libraries and IDL types for find_package(qcar), and the example participants' sources.")

include(CPack)
