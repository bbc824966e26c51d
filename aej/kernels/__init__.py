"""CasADi kernels: symbolic pieces, per-point functions, compilation, buffers, bundles."""
