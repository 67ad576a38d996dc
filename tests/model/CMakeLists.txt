srpose_tests(DEPS srpose_model)
