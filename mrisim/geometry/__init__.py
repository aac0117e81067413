"""Rigid geometry every room shares: SO(3), poses, the image grid.

- :mod:`~mrisim.geometry.so3`: projection onto SO(3), rotation angles, skew
  matrices, the left Jacobian;
- :mod:`~mrisim.geometry.pose`: :class:`~mrisim.geometry.pose.Pose`, the state
  vector ``x = [vec(R); d]``, and the ``RigidMotion`` protocol (a pose at any time);
- :mod:`~mrisim.geometry.grid`: the image-grid convention.

Nothing here imports the rest of mrisim.
"""
