find_package(nlohmann_json REQUIRED)
# Every *.cc of datasets/ and its subfolders (the synthetic renderer included).
srpose_library(srpose_datasets DEPS srpose_geometry srpose_model ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
