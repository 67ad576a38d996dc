# Shared compile settings for srpose targets.
set(SRPOSE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})

# An executable's malloc: tcmalloc where CMakeLists.txt found it, listed first among its
# needed libraries (kept without a direct reference) so that every library's allocations
# resolve to it. Never a shared library's: Python's heap is glibc's already.
function(srpose_link_malloc target)
  if(SRPOSE_MALLOC_LIBRARY)
    target_link_options(${target} PRIVATE "LINKER:--push-state,--no-as-needed"
                        "${SRPOSE_MALLOC_LIBRARY}" "LINKER:--pop-state")
  endif()
endfunction()

function(srpose_compile_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # Every library is position-independent (the Python module links them); executables
  # compile the same way (-fPIC, not -fPIE) so that they share the precompiled header.
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "EXECUTABLE")
    set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE OFF)
    target_compile_options(${target} PRIVATE -fPIC)
  endif()
  # GCC's collector runs many times over torch's ~1 GiB of trees per object; a 1 GiB heap
  # before the first collection saves ~10% of the compile time for ~0.1 GiB more memory.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE --param=ggc-min-expand=100 --param=ggc-min-heapsize=1048576)
  endif()
  if(SRPOSE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(SRPOSE_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
  endif()
  # libFuzzer coverage on every srpose target; only the fuzz binaries link the fuzzer main.
  if(SRPOSE_FUZZ)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
  if(SRPOSE_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=${SRPOSE_SANITIZE} -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=${SRPOSE_SANITIZE})
  endif()
endfunction()

# Each layer exports only its own headers: its include root (in the build folder) holds one
# link to the layer's folder, e.g. build/include/srpose_model/srpose/model -> src/srpose/model,
# so a header of a layer the target does not link is not found and the build fails.
# Headers are included by their path from src/ (srpose/<layer>/...).
function(srpose_export_headers name)
  set(root ${CMAKE_BINARY_DIR}/include/${name})
  file(RELATIVE_PATH from_src ${SRPOSE_ROOT}/src ${CMAKE_CURRENT_SOURCE_DIR})
  get_filename_component(parent ${root}/${from_src} DIRECTORY)
  file(MAKE_DIRECTORY ${parent})
  file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR} ${root}/${from_src} SYMBOLIC)
  foreach(extra ${ARGN})  # single headers outside the folder, relative to src/
    get_filename_component(dir ${root}/${extra} DIRECTORY)
    file(MAKE_DIRECTORY ${dir})
    file(CREATE_LINK ${SRPOSE_ROOT}/src/${extra} ${root}/${extra} SYMBOLIC)
  endforeach()
  target_include_directories(${name} PUBLIC ${root})
endfunction()

# srpose_library(NAME [SOURCES ...] DEPS ... [HEADERS ...]): one library per layer, linked
# bottom-up; HEADERS are extra public headers outside the folder (paths from src/).
# Without SOURCES, every *.cc of the folder (and its subfolders) is compiled.
function(srpose_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;HEADERS" ${ARGN})
  if(NOT ARG_SOURCES)
    file(GLOB_RECURSE ARG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  endif()
  add_library(${name} STATIC ${ARG_SOURCES})
  # Each object loads the ~0.57 GB precompiled header (~4.8 s on a Zen 3): batches of a
  # layer's files load it once.
  if(SRPOSE_UNITY)
    set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
  endif()
  srpose_export_headers(${name} ${ARG_HEADERS})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
  # torch/torch.h dominates compile time; one precompiled header serves every layer.
  if(TARGET srpose_pch)
    target_precompile_headers(${name} REUSE_FROM srpose_pch)
  endif()
  srpose_compile_options(${name})
endfunction()

# Test code is glue around the layers' kernels, which keep the release flags: compiled at -O0
# (with a precompiled header of its own, torch and gtest, built the same way) its objects
# take half the time, about a quarter of a clean build.
function(srpose_test_compile_options target)
  srpose_compile_options(${target})
  if(NOT SRPOSE_OPTIMIZE_TESTS)
    target_compile_options(${target} PRIVATE -O0)
  endif()
endfunction()

# LABELS go on every test of the binary (ctest -L): "cpu" marks the tests whose kernels or
# refusals depend on the CPU class, which .ci/run reruns under SRPOSE_CPU_PROFILE=avx2.
function(srpose_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} srpose_test_main GTest::gtest)
  srpose_link_malloc(${name})
  target_precompile_headers(${name} REUSE_FROM srpose_test_pch)
  srpose_test_compile_options(${name})
  # Fixture and binary locations are compiled into srpose_testing (tests/CMakeLists.txt).
  if(ARG_LABELS)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

# srpose_tests(DEPS ... [CPU_SENSITIVE file ...]): one gtest binary per *_test.cc of the
# calling folder, named <folder>_<file> (e.g. model_checkpoint_test); the CPU_SENSITIVE
# files (names without .cc) are labelled "cpu".
function(srpose_tests)
  cmake_parse_arguments(ARG "" "" "DEPS;CPU_SENSITIVE" ${ARGN})
  get_filename_component(layer ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
  foreach(test ${tests})
    get_filename_component(base ${test} NAME_WE)
    set(labels "")
    if(base IN_LIST ARG_CPU_SENSITIVE)
      set(labels cpu)
    endif()
    srpose_test(${layer}_${base} SOURCES ${test} DEPS ${ARG_DEPS} LABELS ${labels})
  endforeach()
endfunction()
