# Fuzz entry points (fuzz_targets.cc), the corpus replay test (every compiler) and, with
# -DSRPOSE_FUZZ=ON and clang, one libFuzzer binary per target (scripts/fuzz.sh).
add_library(srpose_fuzz_targets STATIC fuzz_targets.cc)
target_include_directories(srpose_fuzz_targets PUBLIC ${SRPOSE_ROOT}/tests)
target_link_libraries(srpose_fuzz_targets PUBLIC srpose_datasets srpose_model)
target_precompile_headers(srpose_fuzz_targets REUSE_FROM srpose_pch)
srpose_compile_options(srpose_fuzz_targets)

srpose_tests(DEPS srpose_fuzz_targets)

if(SRPOSE_FUZZ)
  set(SRPOSE_FUZZ_TARGETS npz feature_pair config checkpoint mapfree_poses mapfree_intrinsics colmap_text
      colmap_binary scannet_npz megadepth_json matterport_json ho3d_json linemod_json)
  foreach(target ${SRPOSE_FUZZ_TARGETS})
    add_executable(fuzz_${target} fuzz_main.cc)
    target_compile_definitions(fuzz_${target} PRIVATE SRPOSE_FUZZ_TARGET="${target}")
    target_link_libraries(fuzz_${target} PRIVATE srpose_fuzz_targets)
    target_precompile_headers(fuzz_${target} REUSE_FROM srpose_pch)
    srpose_compile_options(fuzz_${target})
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  endforeach()
  add_custom_target(fuzz_all)
  foreach(target ${SRPOSE_FUZZ_TARGETS})
    add_dependencies(fuzz_all fuzz_${target})
  endforeach()
endif()
