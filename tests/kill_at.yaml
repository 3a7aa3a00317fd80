# Added to configs/debug.yaml by tests/test_fit_command.py: SIGKILL the run at the start of epoch 1.
trainer:
  callbacks:
    - class_path: tests.training.collect_run.KillAt
      init_args: {epoch: 1}
