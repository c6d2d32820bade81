"""Commands that measure or prepare, never results: the benchmarks and the NLP cache.

Imports: any layer of ``pipeline`` below the entry point (``pipeline.run``).
"""
