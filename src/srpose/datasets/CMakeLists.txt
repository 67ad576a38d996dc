find_package(nlohmann_json REQUIRED)
# Every *.cc of datasets/ and its subfolders (the synthetic renderer included). Pairs are
# images, cameras and poses: nothing here knows the model.
srpose_library(srpose_datasets DEPS srpose_geometry ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_include_directories(srpose_datasets SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
