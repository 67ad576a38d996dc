srpose_tests(DEPS srpose_geometry)
