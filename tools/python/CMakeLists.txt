# The lasernet Python module, importable from the build tree (PYTHONPATH=build/python) and installed
# by cmake --install into the interpreter's site-packages under the install prefix.
pybind11_add_module(lasernet_python MODULE lasernet_module.cpp)
set_target_properties(lasernet_python PROPERTIES OUTPUT_NAME lasernet LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(lasernet_python PRIVATE lasernet_detector lasernet_kitti_labels)
target_include_directories(lasernet_python PRIVATE ${PROJECT_BINARY_DIR}/generated)
configure_file(lasernet.pyi ${PROJECT_BINARY_DIR}/python/lasernet.pyi COPYONLY)
# Relative to the install prefix, so that cmake --install --prefix P puts it under P: Debian's
# interpreter looks in PREFIX/lib/python3.X/dist-packages for a local prefix, others in their
# posix_prefix scheme's platlib.
execute_process(
  COMMAND ${Python_EXECUTABLE} -c
          "import os, sysconfig, sys; v = sys.version_info; print(f'lib/python{v.major}.{v.minor}/dist-packages' if 'deb_system' in sysconfig.get_scheme_names() else os.path.relpath(sysconfig.get_path('platlib', 'posix_prefix', vars={'platbase': '/p', 'base': '/p'}), '/p'))"
  OUTPUT_VARIABLE LASERNET_PYTHON_SITE OUTPUT_STRIP_TRAILING_WHITESPACE)
set(LASERNET_PYTHON_INSTALL_DIR ${LASERNET_PYTHON_SITE} CACHE STRING "Where cmake --install puts the Python module, under the prefix")
install(TARGETS lasernet_python LIBRARY DESTINATION ${LASERNET_PYTHON_INSTALL_DIR})
install(FILES lasernet.pyi DESTINATION ${LASERNET_PYTHON_INSTALL_DIR})
