"""A third-party estimator, loaded by 'plugin_estimator:FirstSample' in a scenario."""

from mrisim.estimators.static import static_fit
from mrisim.geometry.pose import Pose


class FirstSample:
    """Holds the pose of the first usable sample forever (a deliberately poor estimator)."""

    name = "first_sample"

    def __init__(self, *, scale: float = 1.0) -> None:
        if scale <= 0:
            raise ValueError("scale must be positive")
        self.scale = scale
        self._pose = Pose.identity()
        self._b = None
        self._done = False

    def reset(self, setup):
        self._b = setup.observation_matrix
        self._done = False
        self._pose = Pose.identity()

    def update(self, sample):
        if not self._done:
            pose = static_fit(sample.y, self._b)
            if pose is not None:
                self._pose, self._done = pose, True

    def predict(self, t_s):
        return self._pose


#: Not a class: a scenario naming it is refused.
NOT_A_CLASS = 42
