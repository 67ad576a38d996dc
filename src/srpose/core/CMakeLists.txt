# The precompiled header every torch-using target reuses (same flags everywhere).
add_library(srpose_pch STATIC pch.cc)
target_link_libraries(srpose_pch PUBLIC torch)
target_precompile_headers(srpose_pch PUBLIC <torch/torch.h> <vector> <string> <map>)
srpose_compile_options(srpose_pch)

srpose_library(srpose_core
  SOURCES config.cc npz.cc zip.cc file_io.cc runtime.cc progress.cc pickle_check.cc checkpoint_file.cc
    worker_pool.cc
  DEPS torch yaml-cpp spdlog::spdlog ZLIB::ZLIB Threads::Threads)
