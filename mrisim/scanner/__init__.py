"""The scanner: what records the spokes of a scan.

- :mod:`~mrisim.scanner.scanner`: the :class:`~mrisim.scanner.scanner.Scanner`
  and its one recording method (the prospective loop);
- :mod:`~mrisim.scanner.prospective`: one estimator's place in that loop;
- :mod:`~mrisim.scanner.trajectory`: radial spokes, orderings, density compensation;
- :mod:`~mrisim.scanner.spoke_physics`, :mod:`~mrisim.scanner.slice_physics`: the
  signal of a spoke, planar or slice-selective;
- :mod:`~mrisim.scanner.coils`, :mod:`~mrisim.scanner.noise`,
  :mod:`~mrisim.scanner.receive`: receive coils, thermal noise, the receive chain.

Everything here takes plain objects; nothing reads a scenario or reconstructs.
"""
