"""The safety supervisor: one control step as screen -> pose -> estimate -> law -> shape -> command,
with the fallbacks of every stage."""


def __getattr__(name: str) -> object:
    # the names of the module trackmpc/control/supervisor.py of earlier releases, now
    # trackmpc.control.supervisor.controller
    from trackmpc import _moved

    return _moved.forward(__name__, name, "control.supervisor.controller")
