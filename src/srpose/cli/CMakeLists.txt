find_package(nlohmann_json REQUIRED)
# Every subcommand lives in its own .cc of this folder; main.cc only dispatches.
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER cli_sources EXCLUDE REGEX "/main\\.cc$")
srpose_library(srpose_cli SOURCES ${cli_sources}
  DEPS srpose_model srpose_features srpose_api srpose_viz srpose_datasets srpose_train srpose_eval srpose_bench srpose_jobs nlohmann_json::nlohmann_json)

add_executable(srpose main.cc)
target_link_libraries(srpose PRIVATE srpose_cli)
srpose_link_malloc(srpose)
target_precompile_headers(srpose REUSE_FROM srpose_pch)
srpose_compile_options(srpose)
set_target_properties(srpose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
