srpose_tests(DEPS srpose_metrics)
