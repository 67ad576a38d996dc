# Pictures: epipolar lines of a predicted pose (epipolar.cc); plots live beside it.
srpose_library(srpose_viz DEPS srpose_geometry ${OpenCV_LIBS})
target_include_directories(srpose_viz SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
