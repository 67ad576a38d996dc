# Evaluator, matcher baselines, summaries and the map-free submission.
find_package(nlohmann_json REQUIRED)
srpose_library(srpose_eval DEPS srpose_datasets srpose_metrics srpose_viz srpose_model srpose_api
  srpose_features ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_include_directories(srpose_eval SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
