cmake_minimum_required(VERSION 3.18)
project(srpose LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SRPOSE_BUILD_TESTS "Build the unit tests" ON)
option(SRPOSE_OPTIMIZE_TESTS "Compile the tests' own code with the release flags (default -O0)" OFF)
option(SRPOSE_UNITY "Compile each layer's files in batches of 8 (the library objects take ~60% less CPU; an edit recompiles its batch)" ON)
option(SRPOSE_WERROR "Treat warnings as errors in srpose code" ON)
option(SRPOSE_NATIVE "Optimise for the build machine (-march=native); off in what ships" OFF)
set(SRPOSE_SANITIZE "" CACHE STRING "Sanitizers, e.g. address,undefined")
option(SRPOSE_FUZZ "libFuzzer binaries of the parsers (clang only; scripts/fuzz.sh)" OFF)
option(SRPOSE_PYTHON "The srpose Python module (python/; needs pybind11)" ON)
option(SRPOSE_TCMALLOC "Link the srpose executable and the tests with gperftools' tcmalloc where found (freed tensors are reused instead of page-faulted in afresh: a train step ~1.6x faster)" ON)
option(SRPOSE_LLD "Link with LLVM's lld where the compiler takes it (a test binary: 0.1 s against GNU ld's 1.4)" ON)
if(SRPOSE_LLD)
  include(CheckLinkerFlag)
  check_linker_flag(CXX "-fuse-ld=lld" SRPOSE_HAS_LLD)
  if(SRPOSE_HAS_LLD)
    add_link_options(-fuse-ld=lld)
  endif()
endif()
# The Python module links every layer's static library into one shared object.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Torch: Debian's libtorch-dev by default, any LibTorch (CUDA included) via CMAKE_PREFIX_PATH.
find_package(Torch REQUIRED)
# Debian's OpenCV, yaml-cpp, spdlog and GoogleTest use the C++11 std::string ABI, like
# Debian's LibTorch and PyPI's since 2.7; a LibTorch built with the old ABI cannot link
# with them.
if(TORCH_CXX_FLAGS MATCHES "_GLIBCXX_USE_CXX11_ABI=0")
  message(FATAL_ERROR "the LibTorch at ${TORCH_INSTALL_PREFIX} uses the pre-C++11 ABI "
    "(${TORCH_CXX_FLAGS}) but srpose links Debian's libraries: use a C++11-ABI LibTorch")
endif()
# TorchConfig.cmake finds Caffe2 and libc10 through PATHS, which CMake searches after the
# system folders: beside Debian's libtorch-dev, another LibTorch needs CMAKE_PREFIX_PATH at
# its prefix (the folder of lib/ and share/), or the build mixes the two.
get_filename_component(_torch_prefix "${Torch_DIR}/../../.." REALPATH)
get_filename_component(_torch_caffe2 "${Torch_DIR}/../Caffe2" REALPATH)
get_filename_component(_caffe2_dir "${Caffe2_DIR}" REALPATH)
foreach(_lib ${TORCH_LIBRARY} ${c10_LIBRARY})
  get_filename_component(_lib "${_lib}" REALPATH)
  string(FIND "${_lib}" "${_torch_prefix}/" _at)
  if(NOT _at EQUAL 0 OR NOT _caffe2_dir STREQUAL _torch_caffe2)
    message(FATAL_ERROR "the LibTorch of ${Torch_DIR} came with ${_lib} and Caffe2 from "
      "${Caffe2_DIR}: set CMAKE_PREFIX_PATH to its prefix (the folder of lib/ and share/)")
  endif()
endforeach()
# PyPI's libtorch.so exports its own copy of std::filesystem (built with its older
# toolchain; its remove_all jumps to address 0 here). With libstdc++ first among every
# binary's needed libraries the loader binds those symbols to the system's libstdc++.
if(Torch_VERSION VERSION_GREATER_EQUAL 2.0)
  add_link_options("LINKER:--push-state,--no-as-needed" "-lstdc++" "LINKER:--pop-state")
endif()
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
# glibc's malloc returns every block over 32 MiB (its largest mmap threshold) to the kernel
# when freed, so each training step page-faults its activations in again (docs/PERFORMANCE.md,
# "The allocator"). Sanitizers bring their own malloc.
set(SRPOSE_MALLOC_LIBRARY "")
if(SRPOSE_TCMALLOC AND NOT SRPOSE_SANITIZE)
  find_library(SRPOSE_TCMALLOC_LIBRARY NAMES tcmalloc_minimal libtcmalloc_minimal.so.4)
  if(SRPOSE_TCMALLOC_LIBRARY)
    set(SRPOSE_MALLOC_LIBRARY ${SRPOSE_TCMALLOC_LIBRARY})
  endif()
endif()
if(SRPOSE_MALLOC_LIBRARY)
  message(STATUS "srpose: malloc from ${SRPOSE_MALLOC_LIBRARY}")
else()
  message(STATUS "srpose: glibc's malloc (scripts/setup.sh installs libtcmalloc-minimal4)")
endif()

include(cmake/SrposeTargets.cmake)

# The layers bottom-up: each links only layers listed before it (tests/scripts/layers_test.py).
foreach(layer core geometry features datasets model metrics viz api train eval bench jobs cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/srpose/${layer}/CMakeLists.txt)
    add_subdirectory(src/srpose/${layer})
  endif()
endforeach()

if(SRPOSE_PYTHON)
  add_subdirectory(python)
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/examples/CMakeLists.txt)
  add_subdirectory(examples)
endif()

if(SRPOSE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
