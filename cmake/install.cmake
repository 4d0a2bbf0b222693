# Install rules and the exported package, so that other projects can
#   find_package(osteoscale) and link osteoscale::fit, osteoscale::landmarks, ...
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(OSTEOSCALE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/osteoscale)
# One export set per module, so that a consumer of osteoscale::fit loads (and must find
# the packages of) fit and what it links, and never VTK, MPI or assimp.
set(components_file ${PROJECT_BINARY_DIR}/osteoscaleComponents.cmake)
file(WRITE ${components_file} "# Generated: each module's modules, packages and VTK components.\n")
set(names "")
foreach(module IN LISTS OSTEOSCALE_MODULES)
  string(REGEX REPLACE "^osteoscale_" "" name ${module})
  list(APPEND names ${name})
  install(TARGETS ${module} EXPORT osteoscale_${name}Targets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(EXPORT osteoscale_${name}Targets NAMESPACE osteoscale:: DESTINATION ${OSTEOSCALE_CMAKE_DIR})
  foreach(kind INTERNAL PACKAGES VTK)
    get_property(values GLOBAL PROPERTY OSTEOSCALE_${kind}_${name})
    file(APPEND ${components_file} "set(_osteoscale_${kind}_${name} \"${values}\")\n")
  endforeach()
endforeach()
file(APPEND ${components_file} "set(_osteoscale_MODULES \"${names}\")\n")
install(FILES ${components_file} DESTINATION ${OSTEOSCALE_CMAKE_DIR})
install(DIRECTORY lib/include/osteoscale DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(TARGET osteoscale)
  install(TARGETS osteoscale RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

configure_package_config_file(cmake/osteoscaleConfig.cmake.in
  ${PROJECT_BINARY_DIR}/osteoscaleConfig.cmake
  INSTALL_DESTINATION ${OSTEOSCALE_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/osteoscaleConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/osteoscaleConfig.cmake ${PROJECT_BINARY_DIR}/osteoscaleConfigVersion.cmake
  DESTINATION ${OSTEOSCALE_CMAKE_DIR})
