"""Control (paper §4): the task function and its control law, velocity limits, target-motion estimators."""
