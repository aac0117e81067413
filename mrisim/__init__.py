"""mrisim: simulate 2D radial MRI with prospective motion correction.

A ground-truth rigid-motion trajectory moves an analytic phantom spoke by spoke;
before each spoke a pluggable pose estimator predicts the pose from noisy,
delayed tracker samples, the scanner rotates and shifts the FOV with it, and
the reconstructed image is scored against the motion-free gold standard.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mrisim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
