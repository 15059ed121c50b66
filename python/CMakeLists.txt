# The Python package `handfit`: a pybind11 module over the stage libraries plus pure-Python parts
# (the dataset loader), assembled in build/python/handfit/ so that
#   PYTHONPATH=build/python python3 -c "import handfit"
# works straight after the build. Debian's interpreter, pybind11 and numpy (python3-pybind11,
# pybind11-dev, python3-numpy); numpy's headers are not needed (pybind11 reaches numpy at run time).

# Build and test against the system interpreter (Debian's /usr/bin/python3, whose numpy is the
# packaged one), not whichever python3 comes first on PATH (a pyenv shim, say).
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Interpreter the Python module is built for and tested with")
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
# tests/python runs pytest with the same interpreter.
set(HANDFIT_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL "")
find_package(pybind11 2.6 REQUIRED CONFIG)

set(HANDFIT_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/handfit)
set(handfit_python_libs handfit_core handfit_hand handfit_fitter handfit_renderer handfit_vision handfit_scenes
                        handfit_dataset)
# The module is a shared object: the static stage libraries it links must be position-independent.
set_target_properties(${handfit_python_libs} PROPERTIES POSITION_INDEPENDENT_CODE ON)

pybind11_add_module(_handfit MODULE
  module.cc convert.cc bind_shape.cc bind_hand.cc bind_fitter.cc bind_tracker.cc bind_render.cc bind_vision.cc bind_dataset.cc)
target_link_libraries(_handfit PRIVATE ${handfit_python_libs} handfit_version_header)
set_target_properties(_handfit PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${HANDFIT_PYTHON_DIR})
handfit_target_options(_handfit)
handfit_unity_build(_handfit)

# The pure-Python files and the type stubs, copied next to the module on every build.
set(handfit_python_files __init__.py _handfit.pyi dataset.py py.typed)
set(copied)
foreach(f ${handfit_python_files})
  add_custom_command(OUTPUT ${HANDFIT_PYTHON_DIR}/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/handfit/${f}
                             ${HANDFIT_PYTHON_DIR}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/handfit/${f})
  list(APPEND copied ${HANDFIT_PYTHON_DIR}/${f})
endforeach()
add_custom_target(handfit_python ALL DEPENDS ${copied} _handfit)

# cmake --install: into the interpreter's platform site folder under the prefix
# (lib/python3.11/dist-packages on Debian, which /usr/local is on sys.path for).
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                OUTPUT_VARIABLE handfit_platlib OUTPUT_STRIP_TRAILING_WHITESPACE)
if(handfit_platlib MATCHES "dist-packages")
  set(handfit_site dist-packages)
else()
  set(handfit_site site-packages)
endif()
set(HANDFIT_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/${handfit_site}"
    CACHE STRING "Where cmake --install puts the handfit package, relative to the prefix")
install(TARGETS _handfit LIBRARY DESTINATION ${HANDFIT_PYTHON_INSTALL_DIR}/handfit COMPONENT python)
foreach(f ${handfit_python_files})
  install(FILES handfit/${f} DESTINATION ${HANDFIT_PYTHON_INSTALL_DIR}/handfit COMPONENT python)
endforeach()
