srpose_tests(DEPS srpose_viz)
