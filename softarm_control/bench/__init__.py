"""Benchmarks for the results report."""

# The public modules (their own __all__ name what each offers).
__all__ = ['accuracy', 'bags', 'compute', 'detector', 'fuzz_protocol',
           'graph', 'latency', 'launched', 'physics', 'readme', 'report',
           'seeds', 'sim', 'soak', 'sofm']
