"""The controller contract: what a joint-level controller sees each sample and returns.

A new controller subclasses :class:`Controller`, names its gains in ``gain_names``
(validated per-joint arrays set in ``__init__``), creates every piece of run state in
:meth:`Controller.reset` and implements :meth:`Controller.update`; registering it in
``tdcac_arm.controllers.CONTROLLERS`` makes it available to scenario files and the CLI.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._params import positive_float, positive_int
from ..errors import TdcacError

__all__ = ["Observation", "Controller"]


@dataclass(slots=True)
class Observation:
    """Everything a controller may use at sample k (time t = k L), as on hardware.

    Arrays have shape (n,) for one run, or (B, n) when the batch executor steps B runs
    together (elementwise controllers then serve the whole batch unchanged).

    Attributes:
        t: sample time, s.
        q: measured (quantised, possibly noisy/delayed) positions, rad or m.
        qdot: backward-difference velocity estimate at k, rad/s or m/s.
        qddot_prev: acceleration estimate at k-1, rad/s^2 or m/s^2 (see tdcac_arm.sensors).
        q_d, qdot_d, qddot_d: reference and its derivatives at t (rad, rad/s, rad/s^2, or m...).
        u_prev: command actually applied over the previous period (after saturation),
            in actuator units (N*m, N or V); zeros at the first sample.
    """

    t: float
    q: np.ndarray
    qdot: np.ndarray
    qddot_prev: np.ndarray
    q_d: np.ndarray
    qdot_d: np.ndarray
    qddot_d: np.ndarray
    u_prev: np.ndarray


class Controller(abc.ABC):
    """Base class of every controller.

    Class attributes a subclass sets:
        name: registry name (scenario ``type``, CLI ``--controllers``).
        gain_names: attributes holding the per-joint gains, each a read-only (n,) float array
            validated in ``__init__``. They are the controller's metadata (:meth:`params`)
            and what the batch executor stacks to (B, n) to run B gain sets at once.
        signal_names: internal signals (e.g. ``H_hat``) that :meth:`update` must store in
            :attr:`signals` on every call, each an array shaped like ``obs.q``; the loop
            logs them after each update.
        decentralised: True when every joint's command depends on that joint only and
            every operation is elementwise in the gain arrays (required for batching).

    Life cycle: ``__init__`` validates gains only; the loop calls :meth:`reset` once
    before the first sample of every run (a controller may be reused for many runs), then
    :meth:`update` once per sample. Until the first reset, ``update`` is a guard that raises
    a TdcacError (the run state does not exist yet); reset removes it, so the per-sample
    call goes straight to the subclass's method.
    """

    name: ClassVar[str] = "controller"
    gain_names: ClassVar[tuple[str, ...]] = ()
    signal_names: ClassVar[tuple[str, ...]] = ()
    decentralised: ClassVar[bool] = True

    def __init__(self, n: int) -> None:
        self.n = positive_int("controller joints", n)
        self.period = 1e-3
        self.signals: dict[str, np.ndarray] = {}
        # an instance attribute shadows the class's update until reset deletes it
        self.update = self._update_before_reset  # type: ignore[method-assign]

    def _update_before_reset(self, obs: Observation) -> np.ndarray:
        raise TdcacError(f"{type(self).__name__}.update was called before reset(period): call "
                         "controller.reset(L) (L the controller period, s) to start a run (a "
                         "subclass's reset must call super().reset(period))")

    def reset(self, period: float) -> None:
        """Start a fresh run with controller period ``period`` (L, s; ConfigError unless a
        finite number > 0).

        Creates the run state: ``period`` and ``signals`` (zeros, shape (n,), one per
        ``signal_names``). Subclasses with memory (integrators, previous errors) create it
        here too, after calling ``super().reset(period)``, and document it in their reset.
        """
        self.period = positive_float("controller period", period)
        self.__dict__.pop("update", None)  # the guard of __init__
        self.signals = {k: np.zeros(self.n) for k in self.signal_names}

    @abc.abstractmethod
    def update(self, obs: Observation) -> np.ndarray:
        """The command u_k for sample k, shape like ``obs.q``, in actuator units (N*m for a
        torque drive, N for a linear one, V for a voltage-driven motor); before saturation,
        which the loop applies. Must set every entry of ``signal_names`` in :attr:`signals`."""

    def params(self) -> dict[str, Any]:
        """Plain-data gains for metadata: ``{gain: list of n floats}`` from ``gain_names``."""
        return {g: getattr(self, g).tolist() for g in self.gain_names}
