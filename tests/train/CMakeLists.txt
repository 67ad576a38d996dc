srpose_tests(DEPS srpose_train)
