srpose_tests(DEPS srpose_features)
