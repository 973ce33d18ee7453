"""One exception hierarchy for the project.

Every message says what was wrong, where (file, field, joint, time) and what to do. The CLI
prints the message on one line and exits non-zero.
"""


class HoapDrakeError(Exception):
    """Base of every error the project raises on purpose."""


class ConfigError(HoapDrakeError):
    """A scenario or configuration file (or a value in one) is invalid."""


class ModelError(HoapDrakeError):
    """A model, joint, posture or limit is invalid."""


class DataError(HoapDrakeError):
    """Input data (a recording, a trajectory array) is malformed."""


class SimulationError(HoapDrakeError):
    """A simulation could not be built or run."""
