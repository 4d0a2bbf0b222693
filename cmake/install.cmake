# Install rules and the exported package, so that other projects can
#   find_package(osteoscale) and link osteoscale::fit, osteoscale::landmarks, ...
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

install(TARGETS ${OSTEOSCALE_MODULES}
  EXPORT osteoscaleTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY lib/include/osteoscale DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(TARGET osteoscale)
  install(TARGETS osteoscale RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

set(OSTEOSCALE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/osteoscale)
install(EXPORT osteoscaleTargets NAMESPACE osteoscale:: DESTINATION ${OSTEOSCALE_CMAKE_DIR})
configure_package_config_file(cmake/osteoscaleConfig.cmake.in
  ${PROJECT_BINARY_DIR}/osteoscaleConfig.cmake
  INSTALL_DESTINATION ${OSTEOSCALE_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/osteoscaleConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/osteoscaleConfig.cmake ${PROJECT_BINARY_DIR}/osteoscaleConfigVersion.cmake
  DESTINATION ${OSTEOSCALE_CMAKE_DIR})
