srpose_library(srpose_geometry DEPS srpose_core Eigen3::Eigen)
