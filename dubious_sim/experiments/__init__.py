"""The experiments: the paper's reproduction and the benchmark."""
