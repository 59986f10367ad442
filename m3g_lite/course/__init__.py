"""Course tooling: what the notebooks and the instructor use around the model."""
