srpose_tests(DEPS srpose_bench)
