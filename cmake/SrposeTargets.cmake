# Shared compile settings for srpose targets.
set(SRPOSE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
set(SRPOSE_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH "The shared/ folder with SPEC fixtures")

function(srpose_compile_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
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

# srpose_library(NAME [SOURCES ...] DEPS ...): one library per layer, linked bottom-up.
# Without SOURCES, every *.cc of the folder (and its subfolders) is compiled.
function(srpose_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  if(NOT ARG_SOURCES)
    file(GLOB_RECURSE ARG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  endif()
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${SRPOSE_ROOT}/src ${SRPOSE_ROOT})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
  # torch/torch.h dominates compile time; one precompiled header serves every layer.
  if(TARGET srpose_pch)
    target_precompile_headers(${name} REUSE_FROM srpose_pch)
  endif()
  srpose_compile_options(${name})
endfunction()

function(srpose_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} srpose_testing GTest::gtest GTest::gtest_main)
  target_precompile_headers(${name} REUSE_FROM srpose_pch)
  srpose_compile_options(${name})
  # Fixture and binary locations are compiled into srpose_testing (tests/CMakeLists.txt).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

# srpose_tests(DEPS ...): one gtest binary per *_test.cc of the calling folder, named
# <folder>_<file> (e.g. model_checkpoint_test).
function(srpose_tests)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  get_filename_component(layer ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
  foreach(test ${tests})
    get_filename_component(base ${test} NAME_WE)
    srpose_test(${layer}_${base} SOURCES ${test} DEPS ${ARG_DEPS})
  endforeach()
endfunction()
