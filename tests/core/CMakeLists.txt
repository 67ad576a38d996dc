srpose_tests(DEPS srpose_core CPU_SENSITIVE precision_test onednn_test)
# build_info_test checks the LibTorch's own record of CUDA against what CMake linked.
if(TARGET torch_cuda)
  target_compile_definitions(core_build_info_test PRIVATE SRPOSE_EXPECT_CUDA=1)
else()
  target_compile_definitions(core_build_info_test PRIVATE SRPOSE_EXPECT_CUDA=0)
endif()
# malloc_test checks the process runs on the malloc CMake linked (empty: glibc's).
target_compile_definitions(core_malloc_test PRIVATE SRPOSE_LINKED_MALLOC="${SRPOSE_MALLOC_LIBRARY}")
