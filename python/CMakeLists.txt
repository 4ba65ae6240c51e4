# The Python module: siftcloud/_siftcloud (pybind11) beside the package's
# Python files, in <build>/python/siftcloud so that PYTHONPATH=<build>/python
# imports it from the build tree. The libraries are built with
# position-independent code for it (the top-level CMakeLists.txt).
# Debian's interpreter, where python3-numpy and python3-pytest install,
# unless another is named (a pyenv or virtualenv python3 earlier on PATH
# lacks them).
if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python 3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG REQUIRED)

# NO_EXTRAS: no link-time optimization (a thin wrapper; it only slowed the
# link) and no stripping.
pybind11_add_module(_siftcloud MODULE NO_EXTRAS siftcloud_module.cc)
target_link_libraries(_siftcloud PRIVATE scm_builder scm_detector scm_common
                      opencv_core)
set(SCM_PYTHON_PACKAGE_DIR ${CMAKE_CURRENT_BINARY_DIR}/siftcloud)
set_target_properties(_siftcloud PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${SCM_PYTHON_PACKAGE_DIR})
set(SCM_PYTHON_FILES __init__.py __init__.pyi py.typed)
foreach(f ${SCM_PYTHON_FILES})
  configure_file(siftcloud/${f} ${SCM_PYTHON_PACKAGE_DIR}/${f} COPYONLY)
endforeach()

# cmake --install <build> --component python: into the interpreter's
# site-packages under the install prefix (SCM_PYTHON_INSTALL_DIR overrides).
if(NOT SCM_PYTHON_INSTALL_DIR)
  execute_process(
    COMMAND ${Python_EXECUTABLE} -c
      "import sysconfig; print(sysconfig.get_path('platlib', vars={'platbase': '${CMAKE_INSTALL_PREFIX}', 'base': '${CMAKE_INSTALL_PREFIX}'}))"
    OUTPUT_VARIABLE SCM_PYTHON_INSTALL_DIR OUTPUT_STRIP_TRAILING_WHITESPACE)
endif()
install(TARGETS _siftcloud LIBRARY DESTINATION ${SCM_PYTHON_INSTALL_DIR}/siftcloud
        COMPONENT python EXCLUDE_FROM_ALL)
foreach(f ${SCM_PYTHON_FILES})
  install(FILES siftcloud/${f} DESTINATION ${SCM_PYTHON_INSTALL_DIR}/siftcloud
          COMPONENT python EXCLUDE_FROM_ALL)
endforeach()

if(SCM_BUILD_TESTS AND NOT SCM_SANITIZE)
  add_test(NAME scm_python_test
           COMMAND env PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR}
                   SCM_BUILD_DIR=${PROJECT_BINARY_DIR}
                   ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${CMAKE_CURRENT_SOURCE_DIR}/tests
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # The README's pip install into a virtual environment, offline.
  add_test(NAME scm_python_install_test
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/python_install_test.sh
                   ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   ${Python_EXECUTABLE}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # The two share the build folder's module.
  set_tests_properties(scm_python_test scm_python_install_test
                       PROPERTIES RESOURCE_LOCK python_module)
endif()
