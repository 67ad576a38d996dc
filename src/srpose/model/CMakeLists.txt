srpose_library(srpose_model
  SOURCES options.cc srpose_model.cc loss.cc checkpoint.cc
  DEPS srpose_geometry)
