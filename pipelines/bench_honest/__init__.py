"""Honest poses: the benchmark of :mod:`aerial_ldp.ld`'s error bars (``python -m pipelines.bench_honest``; the parts are in ``__main__``)."""
