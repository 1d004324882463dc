"""The observer models by name: the built-ins and those installed under the entry-point group
`dubious_sim.observer_models` (docs/method.md section 15), chosen per observer
(`Observer.model`, `Observer.model_params`) or for every observer at once (`parse`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from importlib import metadata

import numpy as np

from dubious_sim.errors import InputError, ScenarioError
from dubious_sim.observers.models.cost_difference import CostDifference
from dubious_sim.observers.models.dragan import Dragan
from dubious_sim.observers.models.heading import Heading
from dubious_sim.observers.models.last_k import LastK
from dubious_sim.observers.models.model import BeliefInputs, ObserverModel
from dubious_sim.world.scenario import Observer, Scenario

ENTRY_POINT_GROUP = "dubious_sim.observer_models"
"""Third-party models register a class (an `ObserverModel`) here under their name."""
BUILT_IN: dict[str, type] = {m.name: m for m in (Dragan, CostDifference, Heading, LastK)}
"""The models every installation has."""
DEFAULT = "dragan"
"""The model of an observer that names none: the paper's."""
PAPER = Dragan()
"""The paper's observer (dragan, beta = 1)."""


class ModelError(InputError, ValueError):
    """A bad model name or parameter; `field` is "model" or "model_params.<name>". The
    scenario's checks and the command line name the file or option before it."""

    def __init__(self, field: str, value: object, expected: str) -> None:
        super().__init__(f"{field} = {value!r}: {expected}")
        self.field, self.value, self.expected = field, value, expected


@functools.cache
def _plugins() -> dict[str, metadata.EntryPoint]:
    found = metadata.entry_points(group=ENTRY_POINT_GROUP)
    return {ep.name: ep for ep in found if ep.name not in BUILT_IN}


def names() -> tuple[str, ...]:
    """Every model name, the built-ins first."""
    return (*BUILT_IN, *sorted(_plugins()))


@functools.cache
def model_class(name: str) -> type:
    """The class registered under `name`.

    Raises:
        ModelError: no such model (the message lists the valid names).
    """
    if name in BUILT_IN:
        return BUILT_IN[name]
    if name not in _plugins():
        raise ModelError("model", name, f"expected one of {', '.join(names())}")
    try:
        loaded = _plugins()[name].load()
    except Exception as exc:  # a broken plug-in is the user's input, reported in one line
        raise ModelError("model", name, f"its entry point in {ENTRY_POINT_GROUP} failed to "
                         f"load: {type(exc).__name__}: {exc}") from None
    if not callable(getattr(loaded, "beliefs", None)) or \
            not isinstance(getattr(loaded, "parameters", None), Mapping):
        raise ModelError("model", name, f"its entry point in {ENTRY_POINT_GROUP} is not an "
                         "ObserverModel (a class with `parameters` and `beliefs`)")
    return loaded


def parameter_names(name: str) -> tuple[str, ...]:
    """The parameters model `name` accepts."""
    return tuple(model_class(name).parameters)


def make(name: str, params: Mapping[str, float] | tuple[tuple[str, float], ...] = ()
         ) -> ObserverModel:
    """The model `name` with parameters (the others at their defaults).

    Raises:
        ModelError: an unknown name or parameter, or a value the model refuses.
    """
    return _make(name, tuple(sorted(dict(params).items())))


@functools.cache
def _make(name: str, params: tuple[tuple[str, float], ...]) -> ObserverModel:
    cls = model_class(name)
    valid = tuple(cls.parameters)
    for key, value in params:
        if key not in valid:
            raise ModelError(f"model_params.{key}", value, f"not a parameter of {name} (valid "
                             f"parameters: {', '.join(valid) or 'none'})")
        if isinstance(value, bool) or not isinstance(value, int | float) or \
                not math.isfinite(value):
            raise ModelError(f"model_params.{key}", value, f"expected {cls.parameters[key]}")
    try:
        return cls(**dict(params))
    except (TypeError, ValueError) as exc:
        key = next((k for k, _ in params if f" {k} = " in f" {exc}"), None)
        if key is None:
            raise ModelError("model_params", dict(params), str(exc)) from None
        raise ModelError(f"model_params.{key}", dict(params)[key],
                         f"expected {cls.parameters[key]}") from None


def parse(text: str) -> ObserverModel:
    """A model from "NAME" or "NAME:k=v,..." (the command line's form), e.g.
    "cost_difference:beta=2".

    Raises:
        ModelError: a bad name, parameter or value (the message lists the valid ones).
    """
    name, _, rest = text.partition(":")
    params: dict[str, float] = {}
    model_class(name)
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq:
            raise ModelError("model_params", item, f"expected k=v (parameters of {name}: "
                             f"{', '.join(parameter_names(name)) or 'none'})")
        try:
            number = float(value)
        except ValueError:
            raise ModelError(f"model_params.{key}", value.strip(), "expected a number") from None
        params[key] = int(number) if number.is_integer() and "." not in value else number
    return make(name, params)


@functools.lru_cache(maxsize=256)
def spec(model: ObserverModel) -> str:
    """The "NAME:k=v,..." form of a model, its parameters in the order it lists them."""
    values = [f"{key}={getattr(model, key):g}" for key in model.parameters
              if isinstance(getattr(model, key, None), int | float)]
    return model.name + (":" + ",".join(values) if values else "")


def is_default(model: ObserverModel) -> bool:
    """True for the paper's observer (dragan, beta = 1)."""
    return isinstance(model, Dragan) and model.beta == 1.0


def beliefs(models: tuple[ObserverModel, ...], inputs: BeliefInputs) -> np.ndarray:
    """Every observer's beliefs under its own model, shape (O, P, N, n): one call per distinct
    model, on the masks of the observers that use it.

    Args:
        models: one per observer, in order.
        inputs: the inputs of every observer.
    """
    inputs.check()
    if len(models) != inputs.visible.shape[0]:
        raise ValueError(f"models: {len(models)} given for {inputs.visible.shape[0]} observers")
    distinct = list(dict.fromkeys(models))
    if len(distinct) == 1:
        return distinct[0].beliefs(inputs)
    n_obs, n_paths, n_steps = inputs.visible.shape
    out = np.empty((n_obs, n_paths, n_steps, inputs.goals.shape[0]))
    for model in distinct:
        rows = np.array([o for o, m in enumerate(models) if m == model])
        part = BeliefInputs(visible=np.ascontiguousarray(inputs.visible[rows]),
                            points=inputs.points, sq_distances=inputs.sq_distances,
                            log_prior=inputs.log_prior, remaining=inputs.remaining,
                            goals=inputs.goals, headings=inputs.headings)
        out[rows] = model.beliefs(part)
    return out


def observer_models(scenario: Scenario) -> tuple[ObserverModel, ...]:
    """Each observer's model, in order (`Observer.model`, `Observer.model_params`).

    Raises:
        ScenarioError: an observer names a bad model or parameter (`check_scenario`).
    """
    return _observer_models(scenario.observers, scenario.name)


@functools.lru_cache(maxsize=64)
def _observer_models(observers: tuple[Observer, ...], label: str) -> tuple[ObserverModel, ...]:
    found = []
    for i, o in enumerate(observers):
        try:
            found.append(make(o.model, o.model_params))
        except ModelError as exc:
            raise ScenarioError(f"{label}: observers[{i}].{exc.field} = {_show(exc.value)}: "
                                f"{exc.expected}") from None
    return tuple(found)


def check_scenario(scenario: Scenario, label: str) -> None:
    """Every observer's model exists and takes its parameters, and every model of
    `[planner] observer_models` too; else one line naming the file and the field.

    Raises:
        ScenarioError: the first bad name or parameter, with the valid ones listed.
    """
    _observer_models(scenario.observers, label)
    for i, text in enumerate(scenario.planner.observer_models):
        try:
            parse(text)
        except ModelError as exc:
            raise ScenarioError(f"{label}: planner.observer_models[{i}] = {text!r}: "
                                f"{exc}") from None


def _show(value: object) -> str:
    return repr(value) if isinstance(value, str) else f"{value}"
