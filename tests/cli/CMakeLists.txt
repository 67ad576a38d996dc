srpose_tests(DEPS srpose_cli)
