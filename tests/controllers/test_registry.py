"""A law of one's own is offered by name: registered here, and in the processes telemanip spawns."""

import multiprocessing as mp
from pathlib import Path

import pytest

from telemanip.controllers import CONTROLLERS, PDComputedTorque, register_controller
from telemanip.errors import ConfigurationError

EXAMPLES = str(Path(__file__).resolve().parents[2] / "examples")


def _laws_in_a_fresh_interpreter(queue) -> None:
    from telemanip.controllers import CONTROLLERS

    queue.put(sorted(CONTROLLERS))


def test_a_law_named_in_the_environment_is_registered_in_a_spawned_process(monkeypatch):
    # what the app's engine process and a sweep's workers do: a clean interpreter that imports telemanip
    monkeypatch.setenv("TELEMANIP_LAWS", "add_a_law:IntegralComputedTorque")
    monkeypatch.syspath_prepend(EXAMPLES)  # a spawned interpreter starts with its parent's sys.path
    context = mp.get_context("spawn")
    queue = context.Queue()
    process = context.Process(target=_laws_in_a_fresh_interpreter, args=(queue,))
    process.start()
    laws = queue.get(timeout=120)
    process.join(60)
    assert "pid_ctc" in laws and set(CONTROLLERS) <= set(laws)


def test_registration_refuses_what_is_not_a_named_law():
    class Unnamed(PDComputedTorque):
        name = ""

    class Impostor(PDComputedTorque):
        name = "smc_ctc"

    with pytest.raises(ConfigurationError, match="not a Controller subclass"):
        register_controller(dict)
    with pytest.raises(ConfigurationError, match="Unnamed has no name"):
        register_controller(Unnamed)
    with pytest.raises(ConfigurationError, match="'smc_ctc' is taken by telemanip.controllers.smc_ctc"):
        register_controller(Impostor)
    assert CONTROLLERS["smc_ctc"].__module__ == "telemanip.controllers.smc_ctc"


def test_a_bad_environment_entry_names_itself():
    from telemanip.controllers import _load

    with pytest.raises(ConfigurationError, match="'nocolon' must read module:Class"):
        _load("nocolon")
    with pytest.raises(ConfigurationError, match="'no_such_module:X'"):
        _load("no_such_module:X")
