srpose_tests(DEPS srpose_core)
