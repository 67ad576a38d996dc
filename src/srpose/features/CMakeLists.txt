srpose_library(srpose_features
  SOURCES options.cc
  DEPS srpose_geometry ${OpenCV_LIBS})
target_include_directories(srpose_features SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
