"""The names of the conflict-resolution policies and deconfliction pipelines, and their factories.

This is the one place that maps a name (a ``--policy`` value, a ROS parameter, a request
field) to the code behind it:

* :func:`make_policy` builds a policy (``random``, ``greedy``, ``milp`` of
  :mod:`l2f_deconflict.policies`; ``lstm`` of :mod:`l2f_deconflict.lstm_policy`);
* :func:`make_pipeline` builds an end-to-end pipeline (the classes of
  :mod:`l2f_deconflict.pipelines` and :class:`~l2f_deconflict.l2f.L2fPipeline`), the
  faithful and improved ones of the classic policies and the learned ones:

  - ``lstm``: the network's per-step argmax face, then Algorithm 1's two sequential
    CA-MPCs;
  - ``lstm-plus``: faces the tube boxes rule out (:func:`~l2f_deconflict.milp.prune`,
    ``possible``) are masked before the argmax, then
    :class:`~l2f_deconflict.pipelines.PlusPipeline` (Algorithm 1, then joint-LP retries
    over repaired, bridged and window-held decisions);
  - ``lstm-plus-seq``: the same cascade with every attempt made by Algorithm 1's two
    sequential CA-MPCs (decentralised).

The learned policy and pipelines take ``model_path`` (default: the shipped model,
:data:`l2f_deconflict.lstm_policy.SHIPPED_MODEL`); torch is imported only when one of
them is built. :func:`register_pipeline` adds a pipeline at run time (an extension, a
test double); nothing registers itself on import.

Options common to the pipeline factories: ``backend`` ("osqp" or "highs") or
``campc_config`` (:class:`~l2f_deconflict.campc.CampcConfig`), and ``milp_config``
(:class:`~l2f_deconflict.milp.MilpConfig`) for the MILP pipelines.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import (
    SMOOTH_INPUT_WEIGHT,
    SMOOTH_RATE_PRESET_WEIGHT,
    SMOOTH_RATE_WEIGHT,
    CampcConfig,
)
from l2f_deconflict.l2f import L2fPipeline
from l2f_deconflict.milp import MilpConfig
from l2f_deconflict.pipelines import JointLpPipeline, MilpCentralPipeline, Pipeline, PlusPipeline
from l2f_deconflict.policies import GreedyPolicy, MilpPolicy, RandomPolicy

# ----------------------------------------------------------------------------- policies

POLICY_NAMES: tuple[str, ...] = ("random", "greedy", "milp", "lstm")
"""Names :func:`make_policy` knows."""

LEARNED_POLICIES: frozenset[str] = frozenset({"lstm"})
"""Policies that run a network and take ``model_path``."""


def make_policy(name: str, model: DoubleIntegrator, *, seed: int | None = None, **options):
    """Build a policy by name.

    Parameters
    ----------
    name : {"random", "greedy", "milp", "lstm"}
        Policy name (``lstm``: the learned CR-S, torch imported only then).
    model : DoubleIntegrator
        Dynamics and bounds (used by ``milp``).
    seed : int, optional
        Seed of ``random``.
    **options
        ``milp``: ``config`` (MilpConfig) and ``fallback`` (a policy); ``lstm``: the
        options of :class:`l2f_deconflict.lstm_policy.LstmPolicy` (e.g. ``model_path``).

    Raises
    ------
    ValueError
        For an unknown name or options the policy does not take.
    """
    if name == "random":
        if options:
            raise ValueError(f"policy 'random' takes no options, got {sorted(options)}")
        return RandomPolicy(seed)
    if name == "greedy":
        if options:
            raise ValueError(f"policy 'greedy' takes no options, got {sorted(options)}")
        return GreedyPolicy()
    if name == "milp":
        unknown = set(options) - {"config", "fallback"}
        if unknown:
            raise ValueError(f"policy 'milp' got unknown options {sorted(unknown)}")
        return MilpPolicy(model, **options)
    if name == "lstm":
        from l2f_deconflict.lstm_policy import LstmPolicy  # torch, only when asked for

        return LstmPolicy(model=model, **options)
    raise ValueError(f"unknown policy name {name!r}; known: {', '.join(POLICY_NAMES)}")


# ----------------------------------------------------------------------------- pipeline options

PipelineFactory = Callable[..., Pipeline]


def campc_config_from_options(options: dict) -> CampcConfig:
    """Pop ``campc_config`` / ``backend`` from factory options (shared by every pipeline)."""
    cfg = options.pop("campc_config", None)
    backend = options.pop("backend", None)
    if cfg is not None and not isinstance(cfg, CampcConfig):
        raise ValueError(f"campc_config must be a CampcConfig, got {type(cfg).__name__}")
    cfg = cfg or CampcConfig()
    if backend is not None:
        try:
            cfg = dataclasses.replace(cfg, backend=backend)
        except ValueError:
            raise ValueError(f"backend must be 'osqp' or 'highs', got {backend!r}") from None
    return cfg


def _milp_config(options: dict) -> MilpConfig:
    cfg = options.pop("milp_config", None)
    if cfg is not None and not isinstance(cfg, MilpConfig):
        raise ValueError(f"milp_config must be a MilpConfig, got {type(cfg).__name__}")
    return cfg or MilpConfig()


def _smooth_config(options: dict, rate_weight: float) -> CampcConfig:
    cfg = campc_config_from_options(options)
    if not cfg.has_input_objective:
        cfg = dataclasses.replace(
            cfg, input_weight=SMOOTH_INPUT_WEIGHT, input_rate_weight=rate_weight
        )
    return cfg


def _no_more(name: str, options: dict) -> None:
    if options:
        raise ValueError(f"pipeline {name!r} got unknown options {sorted(options)}")


# ----------------------------------------------------------------------------- classic pipelines


def _random(model, *, seed=None, **options):
    cfg = campc_config_from_options(options)
    _no_more("random", options)
    return L2fPipeline("random", RandomPolicy(seed), model, cfg)


def _greedy(model, *, seed=None, **options):
    cfg = campc_config_from_options(options)
    _no_more("greedy", options)
    return L2fPipeline("greedy", GreedyPolicy(), model, cfg)


def _milp(model, *, seed=None, **options):
    cfg = campc_config_from_options(options)
    mcfg = _milp_config(options)
    _no_more("milp", options)
    return L2fPipeline("milp", MilpPolicy(model, mcfg), model, cfg)


def _milp_central(model, *, seed=None, **options):
    mcfg = _milp_config(options)
    _no_more("milp-central", options)
    return MilpCentralPipeline("milp-central", model, mcfg)


def _greedy_joint(model, *, seed=None, **options):
    cfg = campc_config_from_options(options)
    _no_more("greedy-joint", options)
    return JointLpPipeline("greedy-joint", GreedyPolicy(), model, cfg)


def _greedy_plus_factory(name: str, joint: bool) -> PipelineFactory:
    def factory(model, *, seed=None, **options):
        cfg = campc_config_from_options(options)
        max_c = options.pop("max_candidates", 6)
        max_r = options.pop("max_repairs", 4)
        _no_more(name, options)
        return PlusPipeline(
            name, GreedyPolicy(), model, cfg, max_candidates=max_c, max_repairs=max_r,
            joint=joint,
        )  # fmt: skip

    factory.__doc__ = f"``{name}``: options ``max_candidates``, ``max_repairs``."
    return factory


def _greedy_smooth(model, *, seed=None, **options):
    cfg = _smooth_config(options, SMOOTH_RATE_WEIGHT)
    _no_more("greedy-smooth", options)
    return L2fPipeline("greedy-smooth", GreedyPolicy(), model, cfg)


def _greedy_smooth_rate(model, *, seed=None, **options):
    cfg = _smooth_config(options, SMOOTH_RATE_PRESET_WEIGHT)
    _no_more("greedy-smooth-rate", options)
    return L2fPipeline("greedy-smooth-rate", GreedyPolicy(), model, cfg)


# ----------------------------------------------------------------------------- learned pipelines


def _lstm_policy(name: str, model, options: dict, mask: bool):
    from l2f_deconflict.lstm_policy import LstmPolicy  # torch, only when asked for

    path = options.pop("model_path", None)
    threads = options.pop("threads", 1)
    try:
        return LstmPolicy(path, threads=threads, mask_impossible=mask, model=model)
    except ValueError as exc:
        raise ValueError(f"pipeline {name!r}: {exc}") from None


def _lstm(model, *, seed=None, **options):
    """``lstm``: options ``model_path``, ``threads``, ``backend`` / ``campc_config``."""
    cfg = campc_config_from_options(options)
    pol = _lstm_policy("lstm", model, options, mask=False)
    _no_more("lstm", options)
    return L2fPipeline("lstm", pol, model, cfg)


def _lstm_plus_factory(name: str, joint: bool) -> PipelineFactory:
    def factory(model, *, seed=None, **options):
        cfg = campc_config_from_options(options)
        max_c = options.pop("max_candidates", 6)
        max_r = options.pop("max_repairs", 4)
        pol = _lstm_policy(name, model, options, mask=True)
        _no_more(name, options)
        return PlusPipeline(
            name, pol, model, cfg, max_candidates=max_c, max_repairs=max_r, joint=joint
        )

    factory.__doc__ = f"``{name}``: options of ``lstm`` plus ``max_candidates``, ``max_repairs``."
    return factory


# ----------------------------------------------------------------------------- the table

_REGISTRY: dict[str, PipelineFactory] = {
    "random": _random,
    "greedy": _greedy,
    "milp": _milp,
    "milp-central": _milp_central,
    "greedy-joint": _greedy_joint,
    "greedy-plus": _greedy_plus_factory("greedy-plus", joint=True),
    "greedy-plus-seq": _greedy_plus_factory("greedy-plus-seq", joint=False),
    "greedy-smooth": _greedy_smooth,
    "greedy-smooth-rate": _greedy_smooth_rate,
    "lstm": _lstm,
    "lstm-plus": _lstm_plus_factory("lstm-plus", joint=True),
    "lstm-plus-seq": _lstm_plus_factory("lstm-plus-seq", joint=False),
}

LEARNED_PIPELINES: frozenset[str] = frozenset({"lstm", "lstm-plus", "lstm-plus-seq"})
"""Pipelines that run a network and take ``model_path``."""

PIPELINE_NAMES: tuple[str, ...] = tuple(_REGISTRY)
"""Names :func:`make_pipeline` knows (kept current by :func:`register_pipeline`)."""


def pipeline_names() -> tuple[str, ...]:
    """Names currently registered (including ones added by :func:`register_pipeline`)."""
    return tuple(_REGISTRY)


def register_pipeline(name: str, factory: PipelineFactory, *, replace: bool = False) -> None:
    """Register ``factory(model, *, seed=None, **options) -> Pipeline`` under ``name``.

    Raises
    ------
    ValueError
        For an empty name, a non-callable factory, or a name already taken (unless
        ``replace``).
    """
    global PIPELINE_NAMES
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise ValueError(f"factory for {name!r} must be callable, got {factory!r}")
    if name in _REGISTRY and not replace:
        raise ValueError(f"pipeline name {name!r} is already registered")
    _REGISTRY[name] = factory
    PIPELINE_NAMES = tuple(_REGISTRY)


def make_pipeline(
    name: str, model: DoubleIntegrator, *, seed: int | None = None, **options
) -> Pipeline:
    """Build a registered pipeline.

    Parameters
    ----------
    name : str
        One of :func:`pipeline_names`.
    model : DoubleIntegrator
        Dynamics and bounds.
    seed : int, optional
        Seed of stochastic policies (``random``).
    **options
        Factory options (module docstring; ``model_path`` for :data:`LEARNED_PIPELINES`).

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or unknown options.
    """
    if name not in _REGISTRY:
        raise ValueError(f"unknown pipeline name {name!r}; known: {', '.join(_REGISTRY)}")
    if not isinstance(model, DoubleIntegrator):
        raise ValueError(f"model must be a DoubleIntegrator, got {type(model).__name__}")
    return _REGISTRY[name](model, seed=seed, **options)
