"""``mrisim figures``: regenerate ``results/`` from ``scenarios/``.

- :mod:`~mrisim.reproduce.figures`: every scenario, sweep and study, in order;
- :mod:`~mrisim.reproduce.readme`: ``results/README.md`` from what they wrote.
"""
