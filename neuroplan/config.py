"""Typed, frozen, strictly validated configuration: one dataclass per ``params.yaml`` section.

The dataclass defaults *are* the default profile. ``profiles/<name>.yaml`` holds only the keys a
profile overrides; :func:`profile_params` merges it onto the defaults. The library receives these
objects; it never reads ``params.yaml`` itself (stages and the CLI do, through :func:`load_params`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from neuroplan.errors import ConfigError

# Widest layer a params file may ask for: 32x the paper's 512; a 16384-wide square layer is already
# 1 GiB of float32 weights. Larger values are typos that end in torch's allocation tracebacks.
MAX_WIDTH = 16384


def _f(
    default: Any,
    help: str,
    ge: float | None = None,
    le: float | None = None,
    gt: float | None = None,
    omit_default: bool = False,
) -> Any:
    """A field with a help text and an optional numeric range.

    ``omit_default``: :func:`to_dict` leaves the field out while it holds its default, so a field
    added later does not change the hash (and the outputs) of configs that do not use it.
    """
    meta = {"help": help, "ge": ge, "le": le, "gt": gt, "omit_default": omit_default}
    if isinstance(default, (dict, list)):
        return field(default_factory=lambda: json.loads(json.dumps(default)), metadata=meta)
    if dataclasses.is_dataclass(default):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


# The scene families (SceneConfig.obstacle_placement; rules in neuroplan/sim/sampling.py PLACEMENTS).
OBSTACLE_PLACEMENTS = ("midpoint", "anywhere")
# How a TM sees the box (models/tm.py): the state's centre + quaternion, + its rotation matrix, or +
# points of the start->goal EE segment in the box's frame.
OBSTACLE_INPUTS = ("quat", "matrix", "line")
PAPER_FAMILY = "midpoint"  # the paper's box rule: its Table 2 is reproduced on this family


@dataclass(frozen=True)
class SceneConfig:
    time_step: float = _f(1 / 240, "physics step (s)", gt=0, le=0.05)
    gravity: float = _f(-9.81, "gravity along z (m/s^2)", le=0)
    action_repeat: int = _f(3, "simulation steps per env step", ge=1, le=50)
    dq_max: float = _f(0.0625, "max commanded |dtheta| per joint per env step (rad)", gt=0, le=0.5)
    # The original 200 N m saturates under gravity: the arm then oscillates by ~0.1-0.2 rad while
    # holding a target; 500 settles within ~8 env steps (docs/DECISIONS.md).
    motor_force: float = _f(500.0, "position-control max force (N m)", gt=0)
    max_velocity: float = _f(10.0, "position-control max joint velocity (rad/s)", gt=0)
    position_gain: float = _f(0.7, "position-control position gain", gt=0, le=1)
    # The original setup's 0.3 makes joint 7 (light, carrying the magnet) oscillate by ~0.04 rad per
    # env step and lag up to 0.5 rad at action_repeat 3; 1.0 tracks within ~0.02 rad (docs/DECISIONS.md).
    velocity_gain: float = _f(1.0, "position-control velocity gain", ge=0, le=1)
    magnet_radius: float = _f(0.05, "attach radius: EE point to cube centre (m)", gt=0, le=0.2)
    tool_radius: float = _f(0.03, "magnet cylinder radius (m)", gt=0, le=0.1)
    tool_length: float = _f(0.06, "magnet cylinder length (m); EE point is its far face", gt=0, le=0.2)
    cube_size: float = _f(0.05, "goal cube edge (m)", gt=0, le=0.2)
    obstacle_size: list = _f([0.10, 0.30, 0.20], "obstacle box full extents x,y,z (m), constant")
    obstacle_drop: float = _f(0.07, "obstacle centre below the start-EE/goal midpoint (m)", ge=0, le=0.5)
    obstacle_jitter: float = _f(0.05, "uniform jitter of the obstacle centre per axis (m)", ge=0, le=0.3)
    # Where the box goes (neuroplan/sim/sampling.py, PLACEMENTS): "midpoint" is the paper's rule
    # (obstacle_drop below the start-EE/goal midpoint, +-obstacle_jitter); "anywhere" puts it on the
    # straight joint line's EE path at a random fraction of the way, spread across, below and above it,
    # so that start and goal do not tell where it is (docs/DECISIONS.md, "Scene families").
    obstacle_placement: Literal[OBSTACLE_PLACEMENTS] = _f(
        "midpoint", "obstacle placement rule (the scene family)"
    )
    goal_radius: list = _f([0.45, 0.75], "goal cube distance from the base, min/max (m)")
    goal_azimuth: float = _f(1.2, "max |azimuth| of the goal cube around +x (rad)", ge=0, le=3.14)
    start_ee_height: list = _f([0.35, 0.75], "start end-effector height range (m)")
    # Position control does not follow straight joint-space segments exactly; below ~2 cm the executed
    # expert paths graze the box (docs/DECISIONS.md).
    clearance: float = _f(0.02, "min robot-obstacle distance counted as free in planning (m)", ge=0, le=0.1)

    def for_family(self, family: str) -> SceneConfig:
        """This scene with the obstacle placement rule ``family`` (the data of one scene family)."""
        return dataclasses.replace(self, obstacle_placement=family)


@dataclass(frozen=True)
class DataConfig:
    seed: int = _f(20260101, "base seed; every shard seed derives from it", ge=0)
    workers: int = _f(0, "worker processes (0 = all cores)", ge=0, le=256)
    shard_transitions: int = _f(2000, "transitions per shard", ge=1)
    shard_trajectories: int = _f(25, "trajectories per shard", ge=1)
    d1_transitions: int = _f(60000, "D1 size (FM training)", ge=1)
    d1_steps_per_setup: int = _f(10, "consecutive transitions per D1 setup", ge=2, le=200)
    d2_transitions: int = _f(60000, "D2 size (IM training), one per setup", ge=1)
    test_transitions: int = _f(6000, "FM/IM test size, split evenly in 3 categories", ge=3)
    obstacle_fraction: float = _f(0.9, "share of transitions/trajectories in obstacle setups", ge=0, le=1)
    colliding_fraction: float = _f(0.8, "share of colliding among obstacle transitions", ge=0, le=1)
    magnet_fraction: float = _f(0.1, "share of transitions near the cube with magnet switching", ge=0, le=1)
    d3_trajectories: int = _f(1200, "D3 size (TM training)", ge=1)
    tm_test_trajectories: int = _f(400, "TM test size (half without obstacle)", ge=2)
    max_states: int = _f(52, "max states per expert trajectory", ge=3, le=500)


@dataclass(frozen=True)
class PlannerConfig:
    range: float = _f(0.5, "RRT-Connect max extension (rad)", gt=0, le=6)
    goal_bias: float = _f(0.1, "goal bias (OMPL RRTConnect ignores it; kept for other planners)", ge=0, le=1)
    edge_resolution: float = _f(
        0.01, "joint-space distance between edge collision checks (rad)", gt=0, le=0.5
    )
    # 3000: the expert's solved queries took <= 1.7k iterations (60 default obstacle setups), and a
    # hopeless query fails in ~0.2 s instead of running out the clock (docs/DECISIONS.md).
    max_iterations: int = _f(3000, "RRT-Connect iterations per query before giving up (reproducible)", ge=1)
    timeout: float = _f(
        10.0,
        "wall-clock cap per baseline / hybrid RRT-Connect query (s); the expert: max_iterations only",
        gt=0,
        le=600,
    )
    shortcut_iterations: int = _f(60, "random shortcut attempts after planning", ge=0)
    candidates: int = _f(1, "expert plans per query; the shortest after shortcutting is kept", ge=1, le=32)
    checker: Literal["pybullet", "spheres"] = _f(
        "pybullet", "expert's collision check: PyBullet distances, or the batched sphere checker"
    )
    # 0.14 m, not the planning clearance: imitating a path that grazes the box at 2 cm fails with any
    # error above 2 cm; supervised TM5 went from c 68 % (0.02) to 15-24 % (0.10) and 9-11 % (0.14)
    # (ablations.yaml, docs/DECISIONS.md).
    margin: float = _f(
        0.14,
        "obstacle distance the expert keeps where start and goal allow (m; >= scene.clearance)",
        ge=0,
        le=0.3,
    )


@dataclass(frozen=True)
class TrainConfig:
    lr: float = _f(1e-3, "AdamW learning rate", gt=0, le=1)
    weight_decay: float = _f(1e-4, "AdamW weight decay", ge=0, le=1)
    batch_size: int = _f(256, "minibatch size", ge=1)
    epochs: int = _f(30, "max epochs", ge=0)
    grad_clip: float = _f(2.0, "gradient-norm clip", gt=0)
    val_fraction: float = _f(0.1, "share of setups held out for validation", gt=0, le=0.5)
    patience: int = _f(8, "early stopping patience in epochs (0 = off)", ge=0)
    seed: int = _f(0, "training seed (init, shuffling, split)", ge=0)


@dataclass(frozen=True)
class FMConfig:
    trunk: list = _f([512], "shared trunk widths")
    head_hidden: int = _f(128, "hidden width of each output head", ge=1, le=MAX_WIDTH)
    activation: Literal["tanh", "relu", "gelu"] = _f("tanh", "hidden activation")
    head_weights: dict = _f({}, "per-head loss weights (missing heads weigh 1)")
    cube_gate: bool = _f(True, "scale the cube heads' change by a learned gate: a resting cube is copied")
    collision_weight: float = _f(
        1.0, "BCE weight of the collision head p(collided | s, a); 0 = no head", ge=0
    )
    train: TrainConfig = _f(TrainConfig(), "optimisation")


@dataclass(frozen=True)
class ContactConfig:
    """The contact head (neuroplan/models/contact.py): p(the commanded next configuration comes
    within ``margin`` of the box), labelled by PyBullet's distance."""

    hidden: list = _f([32, 32], "hidden widths of the per-sphere MLP")
    activation: Literal["tanh", "relu", "gelu"] = _f("relu", "hidden activation")
    margin: float = _f(0.005, "contact: robot-box distance at most this (m)", ge=0, le=0.05)
    per_query: int = _f(40, "labelled configurations per D3 query (lines and bent paths)", ge=1)
    train: TrainConfig = _f(TrainConfig(lr=3e-3, epochs=30, patience=5, batch_size=512), "optimisation")


@dataclass(frozen=True)
class IMConfig:
    hidden: list = _f([512, 512, 512], "hidden widths")
    activation: Literal["tanh", "relu", "gelu"] = _f("tanh", "hidden activation")
    dtheta_weight: float = _f(7.0, "loss weight of MSE(dtheta)", ge=0)
    dmgt_weight: float = _f(1.0, "loss weight of MSE(dmgt)", ge=0)
    train: TrainConfig = _f(TrainConfig(), "optimisation")


@dataclass(frozen=True)
class PriorWeights:
    spacing: float = _f(1.0, "even spacing: variance of step lengths / mean^2", ge=0)
    step_cap: float = _f(1.0, "squared excess of steps over step_cap_m", ge=0)
    angle: float = _f(1.0, "sharp angles: mean (1 - cos) between segments", ge=0)
    length: float = _f(1.0, "path length over straight-line distance, minus one", ge=0)
    backtrack: float = _f(1.0, "back-tracking: negative progress along start->goal", ge=0)
    step_cap_m: float = _f(0.05, "step length above which the step-cap term acts (m)", gt=0)


@dataclass(frozen=True)
class TMConfig:
    n_timesteps: int = _f(50, "predicted states per trajectory (horizon T-1)", ge=2, le=500)
    d_shared: int = _f(128, "shared layer width after the GRU stack", ge=1, le=MAX_WIDTH)
    w_init: float = _f(0.5, "weight of L_init", ge=0)
    w_goal: float = _f(3.0, "weight of L_goal", ge=0)
    w_ef: float = _f(5.0, "weight of the EE term inside L_init / L_goal", ge=0)
    stop_gradient: bool = _f(True, "detach the rectified target")
    # True: with the last epoch's weights the supervised TM5 got c 23.5 % / m 74.5 %, with the best
    # validation epoch's c 15.0 % / m 85.0 % (same D3 and seed; ablations tm5_expert_c1, tm5_keep_best).
    keep_best: bool = _f(True, "end a phase with its best-validation weights (else the last epoch's)")
    lr: float = _f(1e-4 * 10, "AdamW learning rate", gt=0, le=1)
    weight_decay: float = _f(1e-4, "AdamW weight decay", ge=0)
    batch_size: int = _f(64, "trajectories per batch", ge=1)
    grad_clip: float = _f(2.0, "gradient-norm clip", gt=0)
    eval_every: int = _f(10, "geometric evaluation every N epochs", ge=1)
    eval_queries: int = _f(200, "TM-test queries used by periodic geometric evaluation", ge=1)
    val_fraction: float = _f(0.1, "share of D3 trajectories held out for the validation loss", gt=0, le=0.5)
    obstacle_input: Literal[OBSTACLE_INPUTS] = _f(
        "quat",
        "how a TM sees the box, unless its variant says: the state's centre + quaternion only, + its "
        "rotation matrix, or + points of the start->goal EE segment in the box's frame (models/tm.py)",
    )
    output: Literal["residual", "plain"] = _f(
        "residual",
        "theta / EE heads: a residual on the start->goal blend, or the values themselves (ablation)",
    )
    seed: int = _f(0, "training seed", ge=0)
    priors: PriorWeights = _f(PriorWeights(), "geometric prior weights")


# The TM training phases, in the order a variant runs them (each is one cached DVC stage).
TM_PHASES: tuple[str, ...] = ("supervised", "priors", "rectify")


@dataclass(frozen=True)
class VariantConfig:
    n_gru: int = _f(2, "GRU layers", ge=1, le=8)
    d_gru: int = _f(256, "GRU width", ge=1, le=MAX_WIDTH)
    supervised_epochs: int = _f(0, "phase 1: supervised epochs on D3", ge=0)
    prior_epochs: int = _f(0, "phase 2: geometric-prior epochs (init/goal + priors)", ge=0)
    rectify_epochs: int = _f(0, "phase 3: rectification epochs", ge=0)
    rectify_prior_scale: float = _f(0.0, "prior weight multiplier during rectification", ge=0)
    w_col: float = _f(0.0, "weight of the collision head's mean p(collision) in rectification (TM6)", ge=0)
    family: Literal[OBSTACLE_PLACEMENTS] = _f(
        "midpoint", "scene family of its D3 and of its Table 2 episodes (one of `families`)"
    )
    obstacle_input: Literal[("tm", *OBSTACLE_INPUTS)] = _f(
        "tm", "how this variant's TM sees the box (as tm.obstacle_input); tm: tm.obstacle_input"
    )
    # Issue 27: rectifications that keep the proposal's joints (neuroplan/training/joint_keeping.py)
    # and a collision head trained on contact distances; the paper's TM1-TM4 keep the defaults.
    rectification: Literal["recursive", "one_step", "fm_track", "contact_track", "contact_kin"] = _f(
        "recursive",
        "rectified target: the paper's FM/IM recursion, or a joint-keeping one",
        omit_default=True,
    )
    track_repeats: int = _f(
        0,
        "FM steps per waypoint at most in fm_track/contact_track training (0 = eval.max_repeats)",
        ge=0,
        le=100,
        omit_default=True,
    )
    collision_head: Literal["fm", "contact", "distance"] = _f(
        "fm",
        "whose p(collision) w_col weighs: the FM's head, the contact head (ablations) or the "
        "distance head (its hinge cost: zero beyond the planner's clearance)",
        omit_default=True,
    )

    def encoding(self, tm: TMConfig) -> str:
        """The obstacle input this variant's TM is built with (one of ``OBSTACLE_INPUTS``)."""
        return tm.obstacle_input if self.obstacle_input == "tm" else self.obstacle_input

    def phase_epochs(self, phase: str) -> int:
        """Epochs of ``phase`` (one of ``TM_PHASES``)."""
        return {"supervised": self.supervised_epochs, "priors": self.prior_epochs}.get(
            phase, self.rectify_epochs
        )


_TM6 = {"n_gru": 1, "d_gru": 64, "rectify_epochs": 160, "w_col": 1.0, "collision_head": "distance"}
_DEFAULT_VARIANTS = {
    "TM1": {"n_gru": 1, "d_gru": 64, "rectify_epochs": 80},
    "TM2": {"n_gru": 2, "d_gru": 256, "rectify_epochs": 80},
    "TM3": {"n_gru": 2, "d_gru": 256, "prior_epochs": 20, "rectify_epochs": 60},
    "TM4": {"n_gru": 2, "d_gru": 256, "supervised_epochs": 20, "rectify_epochs": 60},
    "TM5": {"n_gru": 2, "d_gru": 256, "supervised_epochs": 80},
    # TM6: TM1's network, twice the epochs, and the distance head's hinge term (docs/DECISIONS.md,
    # "TM6 and TM6A weigh the distance head"); w_col 1: the weight that reached most (ablations).
    "TM6": _TM6,
    # The same regimes on the family whose box start and goal do not place (docs/EXPERIMENTS.md).
    # TM5A sees the box as the way seen from it: with centre + quaternion the wrong box cost it 6
    # points of c, with `line` 23 (ablation any_l_line_1200, three seeds; docs/EXPERIMENTS.md).
    "TM5A": {
        "n_gru": 2,
        "d_gru": 256,
        "supervised_epochs": 80,
        "family": "anywhere",
        "obstacle_input": "line",
    },
    "TM6A": {**_TM6, "family": "anywhere"},
}


@dataclass(frozen=True)
class EvalConfig:
    episodes: int = _f(200, "simulator episodes per model x mode x setup (SE of a rate <= 3.5 points)", ge=1)
    max_repeats: int = _f(20, "max env steps a waypoint command is repeated", ge=1)
    tol_cfg: float = _f(0.02, "waypoint reached, Cfg mode: max |theta error| (rad)", gt=0)
    tol_ee: float = _f(0.03, "waypoint reached, EE+IK mode: EE distance (m)", gt=0)
    ik_tol: float = _f(0.02, "IK accepted when its EE error is below this (m)", gt=0)
    timing_queries: int = _f(50, "queries timed per planner", ge=1)
    batch_size: int = _f(200, "batch size for batched TM planning time", ge=1)
    seed: int = _f(7, "episode selection seed", ge=0)
    hybrid_budget: float = _f(1.0, "time budget per TM+hybrid query (s)", gt=0, le=600)
    unscreened: int = _f(100, "obstacle setups of the unscreened evaluation set (no planner screening)", ge=1)


@dataclass(frozen=True)
class TrackingConfig:
    experiment: str = _f("neuroplan", "MLflow experiment name")
    enabled: bool = _f(True, "log to MLflow")


@dataclass(frozen=True)
class Params:
    profile: str = _f("default", "profile these params were written from (shown in the report)")
    scene: SceneConfig = _f(SceneConfig(), "simulation scene")
    data: DataConfig = _f(DataConfig(), "dataset generation")
    planner: PlannerConfig = _f(PlannerConfig(), "RRT-Connect expert / baseline")
    fm: FMConfig = _f(FMConfig(), "forward model")
    im: IMConfig = _f(IMConfig(), "inverse model")
    tm: TMConfig = _f(TMConfig(), "trajectory model, shared by variants")
    variants: dict = _f(_DEFAULT_VARIANTS, "trajectory-model variants (name -> VariantConfig)")
    families: tuple[Literal[OBSTACLE_PLACEMENTS], ...] = _f(
        list(OBSTACLE_PLACEMENTS),
        "scene families with their own D3, TM test and unscreened sets; every TM is tested on each",
    )
    eval: EvalConfig = _f(EvalConfig(), "evaluation")
    tracking: TrackingConfig = _f(TrackingConfig(), "experiment tracking")


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls, globalns=globals())


def _type_name(tp: Any) -> str:
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    return getattr(tp, "__name__", str(tp))


def _check_value(path: str, value: Any, tp: Any, meta: dict) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, path)
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise ConfigError(f"{path}: {value!r} is not allowed; use {_type_name(tp)}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true/false, got {value!r}")
        return value
    if tp in (int, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if tp is int and ok and not float(value).is_integer():
            ok = False
        if not ok:
            raise ConfigError(f"{path}: expected {tp.__name__}, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{path}: {value!r} is not a finite number")
        value = tp(value)
        for key, cmp, word in (
            ("ge", lambda a, b: a >= b, ">="),
            ("le", lambda a, b: a <= b, "<="),
            ("gt", lambda a, b: a > b, ">"),
        ):
            bound = meta.get(key)
            if bound is not None and not cmp(value, bound):
                raise ConfigError(f"{path}: {value!r} is out of range; must be {word} {bound}")
        return value
    if tp is str:
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{path}: expected a non-empty string, got {value!r}")
        return value
    if tp is list:
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise ConfigError(f"{path}: expected a list of numbers, got {value!r}")
        if not all(math.isfinite(v) for v in value):
            raise ConfigError(f"{path}: {value!r} holds a non-finite number")
        return tuple(float(v) if isinstance(v, float) else v for v in value)
    if origin is tuple:  # tuple[X, ...]: a list of X
        if not isinstance(value, list):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        item = typing.get_args(tp)[0]
        return tuple(_check_value(f"{path}[{k}]", v, item, {}) for k, v in enumerate(value))
    if tp is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a mapping, got {value!r}")
        return dict(value)
    raise ConfigError(f"{path}: unsupported type {tp}")  # pragma: no cover


def build(cls: type, data: Any, path: str) -> Any:
    """Validate the mapping ``data`` against dataclass ``cls``; unknown keys are errors."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = _hints(cls)
    # key=str: YAML allows int keys beside str ones, and sorting a mix would raise TypeError.
    unknown = sorted(set(data) - set(fields), key=str)
    if unknown:
        raise ConfigError(f"{path}.{unknown[0]}: unknown key; allowed: {', '.join(fields)}")
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _check_value(f"{path}.{name}", data[name], hints[name], dict(f.metadata))
    obj = cls(**kwargs)
    for name in fields:
        value = getattr(obj, name)
        if isinstance(value, list) and hints[name] is list:
            object.__setattr__(obj, name, tuple(value))
    return obj


def _validate_params(p: Params) -> Params:
    variants = {}
    for name, spec in p.variants.items():
        if not isinstance(name, str) or not name.replace("_", "").isalnum():
            raise ConfigError(f"variants.{name}: variant names must be alphanumeric")
        v = spec if isinstance(spec, VariantConfig) else build(VariantConfig, spec, f"variants.{name}")
        if v.supervised_epochs + v.prior_epochs + v.rectify_epochs == 0:
            raise ConfigError(f"variants.{name}: trains for 0 epochs; set at least one *_epochs > 0")
        variants[name] = v
    if not variants:
        raise ConfigError("variants: define at least one trajectory-model variant")
    families = p.families
    if not families or len(set(families)) != len(families) or set(families) - set(OBSTACLE_PLACEMENTS):
        raise ConfigError(
            f"families: distinct scene families of {list(OBSTACLE_PLACEMENTS)}, got {families!r}"
        )
    for name, v in variants.items():
        if v.family not in families:
            raise ConfigError(f"variants.{name}.family: {v.family!r} is not in families {families}")
    object.__setattr__(p, "variants", variants)
    for key, n in (("obstacle_size", 3), ("goal_radius", 2), ("start_ee_height", 2)):
        val = getattr(p.scene, key)
        if len(val) != n or any(v <= 0 for v in val):
            raise ConfigError(f"scene.{key}: expected {n} positive numbers, got {list(val)}")
    if p.data.d3_trajectories < 2 or p.data.max_states < 3:
        raise ConfigError("data.d3_trajectories: need at least 2 trajectories")
    for key, widths in (("fm.trunk", p.fm.trunk), ("im.hidden", p.im.hidden)):
        # A zero width trains a degenerate model and a negative one crashes torch: refuse both here.
        if not widths or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in widths):
            raise ConfigError(
                f"{key}: expected a non-empty list of positive integer widths, got {list(widths)}"
            )
        if max(widths) > MAX_WIDTH:
            raise ConfigError(f"{key}: width {max(widths)} is above the limit of {MAX_WIDTH}")
    from neuroplan.codec import STATE

    for name in p.fm.head_weights:
        if name not in STATE:
            raise ConfigError(f"fm.head_weights.{name}: unknown head; allowed: {', '.join(STATE)}")
        _check_value(f"fm.head_weights.{name}", p.fm.head_weights[name], float, {"ge": 0})
    return p


def params_from_dict(data: Any, source: str = "params") -> Params:
    """Build and validate the full :class:`Params` from a parsed YAML mapping."""
    try:
        p = build(Params, data, source)
    except ConfigError:
        raise
    return _validate_params(p)


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys (plain YAML keeps the last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                line = key_node.start_mark.line + 1
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r} (line {line})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def read_yaml(path: Path) -> Any:
    """A YAML file parsed strictly: UTF-8, no duplicate keys; every problem a one-line ConfigError."""
    path = Path(path)
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}); save it as UTF-8") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or type(exc).__name__})") from None


def _missing_keys(cls: type, data: Any, path: str) -> list[str]:
    """Keys of ``cls`` (recursively) absent from ``data``. Free-form mappings (variants,
    head_weights) are not descended into: a hand-added variant may rely on the defaults."""
    if not isinstance(data, dict):
        return []
    hints = _hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if f.name not in data:
            out.append(f"{path}{f.name}")
        elif dataclasses.is_dataclass(hints[f.name]):
            out += _missing_keys(hints[f.name], data[f.name], f"{path}{f.name}.")
    return out


def load_params(path: str | Path = "params.yaml") -> Params:
    """Read and validate a params file; every problem is a one-line :class:`ConfigError`.

    A params file lists every key (``neuroplan profile`` writes it so): DVC tracks params per key,
    and a key left out would silently take its default, e.g. a profile without ``variants`` would
    train the default-profile variants.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: params file not found")
    data = read_yaml(path)
    if data is None:
        raise ConfigError(f"{path}: empty; write a full params file with `neuroplan profile default`")
    params = params_from_dict(data, source=path.stem)
    missing = _missing_keys(Params, data, "")
    if missing:
        raise ConfigError(
            f"{path}: key {missing[0]} missing ({len(missing)} missing in all); a params file lists "
            "every key: write one with `neuroplan profile NAME` and edit it"
        )
    return params


def to_dict(obj: Any) -> Any:
    """Plain-YAML view of a config object (tuples become lists, mapping keys strings), so that
    comparisons and hashes are stable; checkpoints and MLflow use it too."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: to_dict(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if not (f.metadata.get("omit_default") and getattr(obj, f.name) == f.default)
        }
    if isinstance(obj, typing.Mapping):
        return {str(k): to_dict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    return obj


def params_hash(*sections: Any) -> str:
    """Short, stable hash of config sections (for meta.json and MLflow tags)."""
    blob = json.dumps([to_dict(s) for s in sections], sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


USER_VARIANTS = "variants.yaml"  # the user's variants: merged over every profile, written by no command


def merge_variants(base: dict, override: dict) -> dict:
    """``base`` variants with ``override`` merged key by key: a variant's fields over the same
    variant's, a new name added, ``NAME: null`` removes that variant."""
    out = dict(base)
    for name, spec in override.items():
        if spec is None:
            out.pop(name, None)
        elif isinstance(spec, dict) and isinstance(out.get(name), dict):
            out[name] = {**out[name], **spec}
        else:
            out[name] = spec
    return out


def deep_merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for k, v in override.items():
        if k == "variants" and isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge_variants(out[k], v)
        elif isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def _yaml_mapping(path: Path, what: str) -> dict:
    """A YAML file that holds a mapping (empty or comments only: ``{}``); one-line errors."""
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}); save it as UTF-8") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of {what}, got {type(data).__name__}")
    return data


def profile_params(profiles_dir: str | Path, name: str, user_variants: str | Path | None = None) -> dict:
    """Defaults, then ``profiles/<name>.yaml``, then the variants in ``user_variants`` (a
    ``variants.yaml``: ``NAME: {field: value}``), each merged key by key (:func:`deep_merge`;
    variants by name and field, ``NAME: null`` drops one)."""
    defaults = to_dict(Params())
    if name == "default":
        merged = defaults
    else:
        path = Path(profiles_dir) / f"{name}.yaml"
        if not path.is_file():
            names = sorted(p.stem for p in Path(profiles_dir).glob("*.yaml"))
            raise ConfigError(
                f"profile {name!r} not found in {profiles_dir}; available: default, {', '.join(names)}"
            )
        merged = deep_merge(defaults, _yaml_mapping(path, "params sections"))
        merged["profile"] = name
    if user_variants is not None:
        merged = deep_merge(merged, {"variants": _yaml_mapping(Path(user_variants), "variants")})
    # Round-trip through the typed config so that every variant is written out in full (DVC tracks
    # each key).
    return to_dict(params_from_dict(merged, source=f"profile {name}"))


__all__ = [
    "USER_VARIANTS",
    "ContactConfig",
    "DataConfig",
    "EvalConfig",
    "FMConfig",
    "IMConfig",
    "Params",
    "PlannerConfig",
    "PriorWeights",
    "SceneConfig",
    "TMConfig",
    "TrackingConfig",
    "TrainConfig",
    "VariantConfig",
    "load_params",
    "params_from_dict",
    "params_hash",
    "profile_params",
]
