"""Systems as values: what the simulator, the protocols and the controllers need to know of a plant.

Design
------
Two immutable objects, so that a third system is data and not a copy of the double pendulum's code paths:

`PlantModel`
    A family of plants with one set of equations: the double pendulum (the acrobot and the pendubot share it)
    or the cart-pole. It carries the names of the state's and the control's components (so their widths),
    the parameter names in the order of the vector ``p`` its symbolic dynamics take, the dotted name of its
    parameter class, which parameter field bounds the control, the rule that turns those bounds into the
    actuation selection, and a factory of its CasADi twin (`SymbolicModel`). The simulator's compiled plant
    step (`workbench.plant`) is built from a `PlantModel` alone, one per model and integrator, so the acrobot
    and the pendubot run the same compiled code; a simulation finds the model of a scenario from the type of
    its parameters (`plant_model_of`).
`System`
    A task on a plant: its name, its `PlantModel`, its actuation (the control components that have a motor),
    its nominal parameters under a given bound, the default time step of its protocols and the names of the
    protocols it defines. `get_system` is the registry (acrobot, pendubot, cart-pole).

Both states are ``[q, dq]``: the first half positions, the second velocities (the simulator's velocity-only
delay relies on it, `PlantModel.n_positions`).

Import direction: this module knows only `models`, and imports CasADi and Pinocchio when a model's dynamics
are first asked for, so that reading the registry stays light (``import workbench`` imports no CasADi). The
protocols themselves need the simulator and live in `workbench`; a system only names the ones it supports
(`System.protocols`), and `System.require_protocol` raises `UnsupportedProtocolError` for the others.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal, Protocol

import numpy as np

from workbench.models.double_pendulum.parameters import ACTUATED_JOINT, PARAMETER_NAMES, SystemName, v2_parameters
from workbench.models.errors import ConfigError, UnknownSystemError, UnsupportedProtocolError, did_you_mean

__all__ = [
    "AI_OLYMPICS_V2",
    "CARTPOLE",
    "CARTPOLE_ROBUSTNESS",
    "CARTPOLE_SUITE",
    "CARTPOLE_SWINGUP",
    "COMBINED",
    "DOUBLE_PENDULUM",
    "PLANT_MODELS",
    "SYSTEMS",
    "V2_SUITE",
    "V3_SUITE",
    "PlantModel",
    "SymbolicModel",
    "System",
    "UnsupportedProtocolError",
    "actuated_joint",
    "check_system",
    "get_system",
    "plant_model_of",
]

Integrator = Literal["rk4", "euler"]

#: Protocol names of `System.protocols`, one spelling each (in every record and cache key): the AI Olympics v2
#: protocol (its performance run and robustness grid), our combined-disturbance test, the EvolSAC cart-pole
#: swing-up and our cart-pole robustness grid.
AI_OLYMPICS_V2 = "ai-olympics-v2"
COMBINED = "workbench-combined-v1"
CARTPOLE_SWINGUP = "cartpole-swingup-v1"
CARTPOLE_ROBUSTNESS = "workbench-cartpole-robustness-v1"
#: The suites (`workbench.suites.base.Suite`) the systems name, as lazy references.
V2_SUITE, CARTPOLE_SUITE = "workbench.suites.v2.suite:SUITE", "workbench.suites.cartpole.suite:SUITE"
V3_SUITE = "workbench.suites.v3.suite:SUITE"


class SymbolicModel(Protocol):
    """The CasADi face of a plant model: expressions of symbols ``x`` (nx), ``u`` (nu), ``p`` (np), ``dt``."""

    def rhs_expr(self, x: Any, u: Any, p: Any) -> Any:
        """State derivative, shape (nx,), for the control ``u`` with the actuation selection applied."""

    def rk4_expr(self, x: Any, u: Any, p: Any, dt: Any) -> Any:
        """State after one classic RK4 step of ``dt`` [s] with ``u`` held, shape (nx,)."""


def _one_passive_joint(bounds: tuple[float, ...]) -> tuple[float, ...]:
    # the double pendulum's rule (spec 1.4): the first joint with a zero limit is passive, at most one
    for j, bound in enumerate(bounds):
        if bound == 0.0:
            return tuple(0.0 if k == j else 1.0 for k in range(len(bounds)))
    return tuple(1.0 for _ in bounds)


def _all_actuated(bounds: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(1.0 for _ in bounds)


def _double_pendulum_dynamics() -> SymbolicModel:
    from workbench.models.double_pendulum.symbolic import symbolic_dynamics

    return symbolic_dynamics()


def _cartpole_dynamics() -> SymbolicModel:
    from workbench.models.cartpole import cartpole_symbolic

    return cartpole_symbolic()


@dataclass(frozen=True, kw_only=True)
class PlantModel:
    """A family of plants sharing one set of equations (see the module docstring).

    Attributes
    ----------
    name : str
        Model name, also the prefix of its compiled functions (``"double_pendulum"``, ``"cartpole"``).
    state_names : tuple of str
        Components of the state, positions first, then the velocities in the same order.
    state_units : tuple of str
        Unit of each state component.
    control_names : tuple of str
        Components of the control ``u`` (torques or forces).
    control_units : tuple of str
        Unit of each control component.
    parameter_names : tuple of str
        Order of the parameter vector ``p`` (the parameters' ``vector()``).
    parameters_class : str
        ``"module:Class"`` of the parameter object (resolved only when needed: no import at registry time).
    limit_field : str
        Field of the parameter object holding the control bound(s) (a float or one per control component).
    selection_rule : callable
        ``rule(bounds) -> diag(B)``: the diagonal of the actuation matrix of the ``"selection"`` actuation
        from the control bounds (the ``"full"`` actuation is the identity).
    dynamics_factory : callable
        Returns the shared `SymbolicModel` (imports CasADi on first call).
    state_box : tuple of float
        Half-widths of the symmetric box of states a controller's contract check draws from (``-box .. box``),
        shape (nx,), in `state_units`.
    csv_columns : tuple of str, optional
        A published header of its trajectory CSV (the AI Olympics' for the double pendulum); None: ``time``,
        the state names and the control names.
    policy_loader : str
        ``"module:attr"`` of ``loader(path, system) -> controller`` for a learned-policy file on this model.
    """

    name: str
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    control_names: tuple[str, ...]
    control_units: tuple[str, ...]
    parameter_names: tuple[str, ...]
    parameters_class: str
    limit_field: str
    selection_rule: Callable[[tuple[float, ...]], tuple[float, ...]]
    dynamics_factory: Callable[[], SymbolicModel]
    state_box: tuple[float, ...]
    csv_columns: tuple[str, ...] | None
    policy_loader: str

    def __post_init__(self) -> None:
        if len(self.state_names) % 2 or len(self.state_units) != len(self.state_names):
            raise ConfigError(f"{self.name}: the state needs as many velocities as positions, each with a unit")
        if not self.control_names or len(self.control_units) != len(self.control_names):
            raise ConfigError(f"{self.name}: the control needs at least one component, each with a unit")

    @property
    def nx(self) -> int:
        """Width of the state."""
        return len(self.state_names)

    @property
    def n_positions(self) -> int:
        """Number of position components (the first half of the state)."""
        return len(self.state_names) // 2

    @property
    def nu(self) -> int:
        """Width of the control."""
        return len(self.control_names)

    @property
    def n_parameters(self) -> int:
        """Width of the parameter vector ``p``."""
        return len(self.parameter_names)

    def describes(self, params: object) -> bool:
        """Whether ``params`` is (an instance of a subclass of) this model's parameter class."""
        return any(f"{c.__module__}:{c.__qualname__}" == self.parameters_class for c in type(params).__mro__)

    def control_limit(self, params: Any) -> tuple[float, ...]:
        """Control bounds of ``params``, shape (nu,), in `control_units`."""
        bounds = tuple(float(v) for v in np.atleast_1d(np.asarray(getattr(params, self.limit_field), float)))
        if len(bounds) != self.nu:
            raise ConfigError(f"{self.name}: {self.limit_field} must have {self.nu} entries, got {bounds!r}")
        return bounds

    def selection(self, params: Any) -> tuple[float, ...]:
        """Diagonal of the ``"selection"`` actuation matrix of ``params``, shape (nu,)."""
        return self.selection_rule(self.control_limit(params))

    def dynamics(self) -> SymbolicModel:
        """The shared CasADi twin (built on first use)."""
        return self.dynamics_factory()

    def step_expr(self, x: Any, u: Any, p: Any, dt: Any, integrator: Integrator) -> Any:
        """One integrator step of the symbolic dynamics with ``u`` held, shape (nx,)."""
        dyn = self.dynamics()
        if integrator == "rk4":
            return dyn.rk4_expr(x, u, p, dt)
        if integrator == "euler":
            return x + dt * dyn.rhs_expr(x, u, p)
        raise ConfigError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")

    def parameters_type(self) -> type:
        """The parameter class itself (imports its module)."""
        module, _, attr = self.parameters_class.partition(":")
        return getattr(importlib.import_module(module), attr)  # type: ignore[no-any-return]


DOUBLE_PENDULUM = PlantModel(
    name="double_pendulum",
    state_names=("q1", "q2", "dq1", "dq2"),
    state_units=("rad", "rad", "rad/s", "rad/s"),
    control_names=("u1", "u2"),
    control_units=("Nm", "Nm"),
    parameter_names=PARAMETER_NAMES,
    parameters_class="workbench.models.double_pendulum.parameters:DoublePendulumParameters",
    limit_field="torque_limit",
    selection_rule=_one_passive_joint,
    dynamics_factory=_double_pendulum_dynamics,
    # every angle the arms can reach wrapped twice, fast velocities
    state_box=(7.0, 7.0, 20.0, 20.0),
    csv_columns=("time", "pos_meas1", "pos_meas2", "vel_meas1", "vel_meas2", "tau_con1", "tau_con2"),
    policy_loader="workbench.controllers.sac:policy_controller",
)

CARTPOLE = PlantModel(
    name="cartpole",
    state_names=("s", "theta", "ds", "dtheta"),
    state_units=("m", "rad", "m/s", "rad/s"),
    control_names=("force",),
    control_units=("N",),
    parameter_names=(
        "mc",
        "mp",
        "L",
        "lc",
        "Ic",
        "bc",
        "bp",
        "g",
    ),  # workbench.models.cartpole.CARTPOLE_PARAMETER_NAMES
    parameters_class="workbench.models.cartpole.parameters:CartPoleParameters",
    limit_field="force_limit",
    selection_rule=_all_actuated,
    dynamics_factory=_cartpole_dynamics,
    # the cart within 1.5 m of the origin at 5 m/s, the pole wrapped twice at 20 rad/s
    state_box=(1.5, 7.0, 5.0, 20.0),
    csv_columns=None,
    policy_loader="workbench.controllers.cartpole_policy:policy_controller",
)

PLANT_MODELS: tuple[PlantModel, ...] = (DOUBLE_PENDULUM, CARTPOLE)


def plant_model_of(params: object) -> PlantModel:
    """The `PlantModel` whose parameter class ``params`` is an instance of.

    Raises
    ------
    ConfigError
        ``params`` is no model's parameter object.
    """
    for model in PLANT_MODELS:
        if model.describes(params):
            return model
    known = ", ".join(m.parameters_class for m in PLANT_MODELS)
    raise ConfigError(f"plant parameters must be one of {known}, got {type(params).__name__}")


def _cartpole_nominal(bound: float | None) -> Any:
    from workbench.models.cartpole import load_cartpole_parameters

    params = load_cartpole_parameters()
    return params if bound is None else params.replace(force_limit=float(bound))


@dataclass(frozen=True, kw_only=True)
class System:
    """A task on a plant: model, actuation, nominal plant, time step and protocols.

    Attributes
    ----------
    name : str
        System name (``--system``).
    model : PlantModel
        Its equations, widths and actuation rule.
    actuated : tuple of int
        Indices of the control components with a motor (the acrobot's elbow ``(1,)``, the pendubot's shoulder
        ``(0,)``, the cart-pole's force ``(0,)``).
    nominal : callable
        ``nominal(bound) -> parameters``: the system's nominal plant with the bound ``bound`` on its actuated
        components (None: the system's own default).
    dt : float
        Default time step of its protocols [s].
    horizon : float
        Episode length of its protocols [s] (the default `SimulationConfig` of ``workbench.simulate``).
    protocols : tuple of str
        Names of the protocols the workbench runs on this system.
    suite : str
        ``"module:attr"`` of its protocol suite (`workbench.suites.base.Suite`: the API's verbs, the parts of a
        compare, the board), resolved by `workbench.suites.base.suite_of`.
    other_suites : tuple of str
        Further suites of the system (the double pendulum's v3), chosen by name (``workbench compare --suite``).
    """

    name: str
    model: PlantModel
    actuated: tuple[int, ...]
    nominal: Callable[[float | None], Any]
    dt: float
    horizon: float
    protocols: tuple[str, ...]
    suite: str
    other_suites: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.actuated or not all(0 <= j < self.model.nu for j in self.actuated):
            raise ConfigError(f"{self.name}: actuated components must be in 0..{self.model.nu - 1}")
        if not (self.dt > 0 and self.horizon > self.dt):
            raise ConfigError(f"{self.name}: need 0 < dt < horizon, got dt={self.dt!r}, horizon={self.horizon!r}")

    @property
    def nx(self) -> int:
        """Width of the state."""
        return self.model.nx

    @property
    def nu(self) -> int:
        """Width of the control."""
        return self.model.nu

    def nominal_parameters(self, bound: float | None = None) -> Any:
        """The nominal plant, with ``bound`` on the actuated components (None: the system's default)."""
        return self.nominal(bound)

    def __reduce_ex__(self, protocol: Any) -> Any:
        # a registered system travels (pickle, a Ray task) as its name and comes back as the registered object,
        # so that identity checks (``system.model is DOUBLE_PENDULUM``) hold in a worker process too
        if SYSTEMS.get(self.name) is self:
            return get_system, (self.name,)
        return super().__reduce_ex__(protocol)

    def require_model(self, model: PlantModel, *, what: str = "this") -> System:
        """Return the system if its plant is ``model`` (the double pendulum, say).

        Raises
        ------
        UnsupportedProtocolError
            The system is of another model: ``what`` needs one of ``model``'s systems.
        """
        if self.model is model:
            return self
        family = model.name.replace("_", " ")
        kin = ", ".join(s.name for s in SYSTEMS.values() if s.model is model)
        raise UnsupportedProtocolError(
            f"{what} needs a {family} ({kin}), not the {self.name}; the {self.name}'s protocols: "
            f"{', '.join(self.protocols)}"
        )

    @property
    def is_double_pendulum(self) -> bool:
        """Whether its plant is the double pendulum (the acrobot, the pendubot)."""
        return self.model is DOUBLE_PENDULUM

    def require_protocol(self, protocol: str) -> None:
        """Raise `UnsupportedProtocolError` unless the system defines ``protocol``."""
        if protocol not in self.protocols:
            raise UnsupportedProtocolError(
                f"the {protocol!r} protocol is not defined for the {self.name}; its protocols: "
                f"{', '.join(self.protocols)}"
            )


def _double_pendulum_system(name: str, actuated: int) -> System:
    def nominal(bound: float | None) -> Any:
        return v2_parameters(name, 6.0 if bound is None else bound)

    return System(
        name=name, model=DOUBLE_PENDULUM, actuated=(actuated,), nominal=nominal, dt=0.002,
        horizon=10.0, protocols=(AI_OLYMPICS_V2, COMBINED), suite=V2_SUITE, other_suites=(V3_SUITE,),
    )  # fmt: skip


#: Every registered system by name.
SYSTEMS: Mapping[str, System] = MappingProxyType(
    {
        **{name: _double_pendulum_system(name, joint) for name, joint in ACTUATED_JOINT.items()},
        # dt: the EvolSAC paper's training step (its protocol samples every 0.05 s, workbench.suites.cartpole.scores)
        "cartpole": System(
            name="cartpole",
            model=CARTPOLE,
            actuated=(0,),
            nominal=_cartpole_nominal,
            dt=0.01,
            horizon=3.0,
            protocols=(CARTPOLE_SWINGUP, CARTPOLE_ROBUSTNESS),
            suite=CARTPOLE_SUITE,
        ),
    }
)


def get_system(name: str | System) -> System:
    """The registered `System` called ``name`` (a `System` is returned as it is).

    Raises
    ------
    UnknownSystemError
        No system of that name; the message lists the known ones.
    """
    if isinstance(name, System):
        return name
    system = SYSTEMS.get(name)
    if system is None:
        raise UnknownSystemError(
            f"unknown system {name!r}; known systems: {', '.join(SYSTEMS)}." + did_you_mean(str(name), SYSTEMS)
        )
    return system


def check_system(system: str) -> SystemName:
    """Return ``system`` if it names a double pendulum (``"acrobot"``, ``"pendubot"``).

    Raises
    ------
    UnsupportedProtocolError
        ``system`` is a registered system of another model (the cart-pole): what asked needs a double pendulum.
    UnknownSystemError
        No registered system has that name.
    """
    # UnknownSystemError with every registered name
    return get_system(system).require_model(DOUBLE_PENDULUM).name  # type: ignore[return-value]


def actuated_joint(system: str) -> int:
    """Index of the actuated joint of a double pendulum (`System.actuated`): 1 (elbow) for the acrobot, 0
    (shoulder) for the pendubot; `check_system`'s errors for any other name."""
    return get_system(check_system(system)).actuated[0]
