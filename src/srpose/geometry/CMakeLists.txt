srpose_library(srpose_geometry
  SOURCES rotation.cc
  DEPS srpose_core Eigen3::Eigen)
