# The srpose Python module: _srpose (the bindings) inside the srpose package, laid out in
# build/python/srpose so that PYTHONPATH=build/python imports it from the build folder;
# `pip install .` (pyproject.toml) installs the same two parts (component "python").
if(DEFINED Python_EXECUTABLE AND NOT EXISTS "${Python_EXECUTABLE}")
  unset(Python_EXECUTABLE CACHE)  # e.g. a removed .venv that `pip install .` built with
endif()
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  # Debian's python3 has numpy (and python3-torch); pyenv's, first on PATH here, does not.
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "the Python the module is built for")
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
# The interpreter the tests run the module with (tests/CMakeLists.txt).
set(SRPOSE_PYTHON_EXECUTABLE ${Python_EXECUTABLE} CACHE INTERNAL "")
find_package(pybind11 2.10 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "SRPOSE_PYTHON needs pybind11 (Debian: apt-get install pybind11-dev, "
    "as scripts/setup.sh does); or configure with -DSRPOSE_PYTHON=OFF")
endif()

# NO_EXTRAS: no LTO over LibTorch-sized static libraries (minutes of linking for nothing).
pybind11_add_module(_srpose MODULE NO_EXTRAS module.cc convert.cc jobs.cc)
target_link_libraries(_srpose PRIVATE srpose_jobs srpose_api srpose_viz)
set_target_properties(_srpose PROPERTIES
  CXX_VISIBILITY_PRESET hidden
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/srpose
  INSTALL_RPATH "${CMAKE_BUILD_RPATH}")
srpose_compile_options(_srpose)

file(GLOB package_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/srpose/*.py)
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/python/srpose)
foreach(f ${package_files})
  get_filename_component(name ${f} NAME)
  file(CREATE_LINK ${f} ${CMAKE_BINARY_DIR}/python/srpose/${name} SYMBOLIC)
endforeach()

install(TARGETS _srpose LIBRARY DESTINATION srpose COMPONENT python)
install(FILES ${package_files} DESTINATION srpose COMPONENT python)
