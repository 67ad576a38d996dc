srpose_tests(DEPS srpose_eval)
