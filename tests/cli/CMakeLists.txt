srpose_tests(DEPS srpose_cli srpose_api)
