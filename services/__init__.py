"""hushtune services: optimizers, baseline, studies, store, executors and the CLI."""
