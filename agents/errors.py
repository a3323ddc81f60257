"""The errors of run folders, all ``ValueError`` (bad input is a ValueError), below every module that raises them."""


class RunFolderError(ValueError):
    """A run folder is missing, incomplete or unreadable."""


class IncompatibleRunError(RunFolderError):
    """A run was trained on an environment this installation does not provide (layout, version, spaces)."""


class IncompleteSaveError(RunFolderError):
    """A save was cut short (its files are from two saves, or one is missing): an older save is complete."""


class RunFolderBusyError(RunFolderError):
    """Another process holds the run folder's lock."""
