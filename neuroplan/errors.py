"""User-facing error type: the CLI prints its message on one line and exits non-zero."""


class NeuroplanError(Exception):
    """An error caused by user input (params, files, checkpoints, data); message is one line."""


class ConfigError(NeuroplanError):
    """Invalid params: unknown key, wrong type or out-of-range value."""


class ArtifactError(NeuroplanError):
    """A missing, truncated, corrupt or wrong-schema artifact file."""


class TrainingError(NeuroplanError):
    """Training cannot continue (non-finite loss or data)."""
