srpose_tests(DEPS srpose_api srpose_viz)
