"""The paper's experiments: result tables and robustness tests, one command each."""
