# What `srpose bench` times: the timing loop and one kind per measure (regressor, detectors,
# pairs, training step, loader, ...), each declaring the flags it reads.
find_package(nlohmann_json REQUIRED)
srpose_library(srpose_bench DEPS srpose_train srpose_eval srpose_api srpose_datasets
  srpose_features srpose_model srpose_metrics ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_include_directories(srpose_bench SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
