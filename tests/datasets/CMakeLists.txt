srpose_tests(DEPS srpose_datasets)
