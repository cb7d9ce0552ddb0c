"""Scenarios: the YAML schema (one block per simulator part), scenario files and their merging,
and :func:`~trackmpc.scenario.run.run` -- YAML in, a closed-loop run out, for every command."""


def __getattr__(name: str) -> object:
    # the names of the module trackmpc/scenario.py of earlier releases, now trackmpc.scenario.spec
    from trackmpc import _moved

    return _moved.forward(__name__, name, "scenario.spec")
