"""The parts of the task interface (`hoap_drake.scenarios.tasks`) that most tasks do without:
a task module imports them under the interface's names, e.g.
``from hoap_drake.scenarios.task_defaults import nothing_needed as needs``."""


def nothing_needed(scenario) -> None:
    """``needs``: the task runs on any machine."""
    return None


def no_references(scenario) -> list:
    """``references``: the task loads no other scenario."""
    return []


def no_preparation(scenario, context) -> None:
    """``prepare``: nothing to do before the diagram exists."""
    return None


def no_hook(scenario, prepared) -> None:
    """``before_finalize``: nothing to add to the plant."""
    return None


def no_metrics(handles, logs: dict) -> dict:
    """``metrics``: the station's metrics are all."""
    return {}


def no_failure(handles, metrics: dict) -> None:
    """``failure``: only the fall monitor fails the run."""
    return None


def no_plots(handles, logs: dict, plots_dir) -> list:
    """``plots``: the station's plots are all."""
    return []
