# Programs that use only the public API (srpose/srpose.h).
add_executable(estimate_pose estimate_pose.cc)
target_link_libraries(estimate_pose PRIVATE srpose_api)
target_precompile_headers(estimate_pose REUSE_FROM srpose_pch)
srpose_compile_options(estimate_pose)
set_target_properties(estimate_pose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
