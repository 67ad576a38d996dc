srpose_tests(DEPS srpose_model CPU_SENSITIVE parity_test fused_forward_test linear_test
             fused_attention_test softmax_rows_test feed_forward_test)
