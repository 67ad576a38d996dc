srpose_library(srpose_features DEPS srpose_geometry ${OpenCV_LIBS})
target_include_directories(srpose_features SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
