# The precompiled header every torch-using target reuses (same flags everywhere).
add_library(srpose_pch STATIC pch.cc)
target_link_libraries(srpose_pch PUBLIC torch)
target_precompile_headers(srpose_pch PUBLIC <torch/torch.h> <vector> <string> <map>)
srpose_compile_options(srpose_pch)

srpose_library(srpose_core
  SOURCES config.cc npz.cc zip.cc file_io.cc runtime.cc progress.cc pickle_check.cc checkpoint_file.cc
    worker_pool.cc onednn.cc build_info.cc precision.cc cuda_memory.cc device_streams.cc cpu_profile.cc registry.cc flag_parse.cc
  DEPS torch yaml-cpp spdlog::spdlog ZLIB::ZLIB Threads::Threads)
# What `srpose --version` reports; a LibTorch with CUDA also names the GPUs it sees.
set(build_info_defs SRPOSE_VERSION="${PROJECT_VERSION}")
if(TARGET torch_cuda)
  list(APPEND build_info_defs SRPOSE_WITH_CUDA)
endif()
set_source_files_properties(build_info.cc PROPERTIES COMPILE_DEFINITIONS "${build_info_defs}")
if(TARGET torch_cuda)
  set_source_files_properties(cuda_memory.cc device_streams.cc PROPERTIES COMPILE_DEFINITIONS
    SRPOSE_WITH_CUDA)
endif()
