"""FUSER training package: the PyTorch mirror of the C++ engine (docs/MODEL_SPEC.md),
its losses, trainer, exporter, metrics and parity checks."""
