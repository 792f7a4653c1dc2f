"""The project's small exception tree. Every message says what is wrong and, where one exists, the fix."""

from __future__ import annotations


class OpenCSIError(Exception):
    """Base of every error this project raises on purpose."""


class ConfigError(OpenCSIError, ValueError):
    """A configuration file or value is invalid; the message names the file and the key."""


class BackendError(OpenCSIError):
    """A backend cannot be created or used."""


class DependencyNotInstalled(BackendError, ImportError):
    """A backend needs an optional package; the message says which ``pip install`` fixes it."""


class LifecycleError(OpenCSIError, RuntimeError):
    """A rig, robot or radio used in the wrong order (for example after ``close()``)."""


class RobotError(OpenCSIError):
    """The robot failed: link lost, no answer, port busy."""


class RobotTimeout(RobotError, TimeoutError):
    """A request to the robot got no answer in time; the message names the request or variable."""


class RadioError(OpenCSIError):
    """The radio failed to record."""


class FormatError(OpenCSIError, ValueError):
    """A file is not in the expected format; the message names the file and the byte offset or key."""


class SurveyError(OpenCSIError):
    """The survey cannot go on (line lost, inconsistent resume state)."""


class FollowerError(SurveyError):
    """A line follower broke its contract while driving (raised, or returned something that is not two
    integer targets within ±500); the message names the follower, the step and the value."""
