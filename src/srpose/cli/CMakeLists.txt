find_package(nlohmann_json REQUIRED)
srpose_library(srpose_cli
  SOURCES args.cc app_config.cc features_io.cc infer.cc config_cmd.cc
  DEPS srpose_model srpose_features nlohmann_json::nlohmann_json)
target_include_directories(srpose_cli PUBLIC ${SRPOSE_ROOT})

add_executable(srpose main.cc)
target_link_libraries(srpose PRIVATE srpose_cli)
target_precompile_headers(srpose REUSE_FROM srpose_pch)
srpose_compile_options(srpose)
set_target_properties(srpose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
