# The whole config of a run and the library jobs built from it: what the CLI's subcommands
# and the Python module both run.
srpose_library(srpose_jobs DEPS srpose_api srpose_train srpose_eval srpose_datasets srpose_features srpose_model)
