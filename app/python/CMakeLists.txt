# The Python module (pybind11): <build>/python/osteoscale/, importable with
# PYTHONPATH=<build>/python; `cmake --install` puts it into site-packages.
find_package(pybind11 2.6 CONFIG REQUIRED)
# NO_EXTRAS: without pybind11's link-time optimisation of this one unit, which took 33 s of
# the build for 15 s without it (the module calls into the static libraries, which are not
# LTO objects, so nothing of theirs was optimised across).
pybind11_add_module(_osteoscale MODULE NO_EXTRAS osteoscale_python.cpp)
target_link_libraries(_osteoscale PRIVATE osteoscale::cohort fmt::fmt)
target_compile_definitions(_osteoscale PRIVATE OSTEOSCALE_VERSION="${PROJECT_VERSION}")
set(OSTEOSCALE_PYTHON_PACKAGE ${CMAKE_BINARY_DIR}/python/osteoscale)
set_target_properties(_osteoscale PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${OSTEOSCALE_PYTHON_PACKAGE})
set(python_files __init__.py __init__.pyi py.typed)
foreach(file IN LISTS python_files)
  configure_file(osteoscale/${file} ${OSTEOSCALE_PYTHON_PACKAGE}/${file} COPYONLY)
endforeach()
if(OSTEOSCALE_INSTALL)
  # Relative to the prefix: Debian's python3.X reads <prefix>/lib/python3.X/dist-packages
  # for /usr/local (the default prefix) and for /usr.
  set(OSTEOSCALE_PYTHON_INSTALL_DIR "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages" CACHE PATH
      "Where `cmake --install` puts the osteoscale Python package, relative to the prefix")
  install(TARGETS _osteoscale LIBRARY DESTINATION ${OSTEOSCALE_PYTHON_INSTALL_DIR}/osteoscale)
  foreach(file IN LISTS python_files)
    install(FILES osteoscale/${file} DESTINATION ${OSTEOSCALE_PYTHON_INSTALL_DIR}/osteoscale)
  endforeach()
endif()
