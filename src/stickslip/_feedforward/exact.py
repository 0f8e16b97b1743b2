"""Causal exact inversion, Eqs. (6)-(9), for minimum-phase models; also block by block.

The state is split into normal-form coordinates ``xi = [y, y', ..., y^(r-1)]`` and internal
coordinates ``eta`` (:class:`~stickslip._feedforward.normalform.NormalForm`); the internal
dynamics ``eta' = A_eta eta + B_xi xi_d`` (eigenvalues: the model's zeros) is integrated forward
in time (exactly, with a quintic Hermite hold on xi_d built from the trajectory's exact
derivatives: :class:`~stickslip._feedforward.normalform.InversePlan`), and the input follows
from Eq. (7), ``u = (y_d^(r) - C A^r x_ref) / (C A^(r-1) B)``. :func:`exact_inverse_blocks`
does it block by block with the state carried over.

For the ideal smooth reconstruction (``hold="cubic"``) the continuous-time model is inverted,
never the zero-order-hold discretization: G(z) of the paper's model has a sampling zero outside
the unit circle, so 1/G(z) diverges. For a DAC's hold (``"zoh"``, ``"foh"``) the held model is
inverted on its samples (:mod:`~stickslip._feedforward.held`): causal in the model's zeros,
with the few samples of preview the sampling zero needs.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from .._actuator.kernels import inverse_state, inverse_stream
from .._actuator.simulate import Hold
from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._waveform.spectral import sample_series
from .._waveform.waveform import Trajectory
from .base import FeedforwardMethod, MethodOutput
from .held import HeldInverse, check_move_edges, held_periodic_inverse, held_periodic_state
from .normalform import InversePlan, periodic_internal_state

__all__ = ["ExactInverse", "exact_inverse_blocks"]


@dataclass(frozen=True)
class ExactInverse(FeedforwardMethod):
    """Causal exact inversion, Eqs. (6)-(9), for minimum-phase models.

    The trajectory must carry derivatives up to r + 1 (Remark 2; y_d^(3) in Eq. (9)).

    Parameters
    ----------
    internal_state
        ``"zero"`` starts the internal dynamics at eta = 0 (with the trajectory starting at
        rest, the actuator starts at rest); ``"periodic"`` starts it on its periodic steady
        state (periodic trajectories only), which removes the start-up transient; ``"auto"``
        (default) is ``"periodic"`` for periodic trajectories and ``"zero"`` for finite moves.
    name
        The method's name in results (default ``"inverse"``).
    hold
        ``"cubic"`` (default): Eqs. (6)-(9) on the continuous model, the input's samples meant
        for a smooth reconstruction. ``"zoh"`` / ``"foh"``: the model held by the DAC is
        inverted so that the output samples equal the desired ones exactly: on a periodic
        trajectory its periodic steady state (each harmonic divided by the held response), on
        a finite move from rest causally in the model's zeros and backward in time (a preview
        of a few tens of samples) in the sampling zeros. ``internal_state="zero"`` on a
        periodic trajectory has no held counterpart and is refused.
    """

    internal_state: Literal["auto", "zero", "periodic"] = "auto"
    name: str = "inverse"
    hold: Hold = "cubic"
    minimum_phase_only: ClassVar[bool] = True

    def derivatives_needed(self, model: ActuatorModel) -> int:
        """r + 1: Eq. (7) reads y_d^(r), the quintic hold on xi_d one derivative more; none with
        a DAC's hold (the held model is inverted on the samples)."""
        return model.relative_degree + 1 if self.hold == "cubic" else 0

    def compute(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The inverse input by Eq. (7) and the model state at t = 0 (Eq. 8)."""
        if self.hold != "cubic":
            return self._held(model, trajectory)
        r = model.relative_degree
        plan = InversePlan.build(model, trajectory.sample_rate_hz)
        start = self.internal_state
        if start == "auto":
            start = "periodic" if trajectory.periodic else "zero"
        if start == "periodic":
            if not trajectory.periodic:
                raise StickslipError(
                    "internal_state='periodic' needs a periodic trajectory; use 'zero' for moves"
                )
            eta0 = periodic_internal_state(plan.form, trajectory.spectrum)
        elif start == "zero":
            eta0 = np.zeros(plan.form.n_internal)
        else:
            raise StickslipError(
                f"unknown internal_state {start!r}; use 'auto', 'zero' or 'periodic'"
            )
        u, _ = plan.run(trajectory.derivatives[: r + 2], eta0)
        x0 = plan.reference_state(trajectory.derivatives[:, 0], eta0)
        return MethodOutput(u, x0, None)

    def _held(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The inverse of the held model (zoh/foh); see the class docstring."""
        fs = trajectory.sample_rate_hz
        hold = self.hold
        start = self.internal_state
        if start not in ("auto", "zero", "periodic"):
            raise StickslipError(
                f"unknown internal_state {start!r}; use 'auto', 'zero' or 'periodic'"
            )
        if trajectory.periodic:
            if start == "zero":
                raise StickslipError(
                    f"internal_state='zero' on a periodic trajectory is defined for the cubic "
                    f"reconstruction only; with hold={hold!r} use 'auto' (the periodic steady "
                    "state) or a finite move from rest"
                )
            spec = held_periodic_inverse(model, trajectory.spectrum, fs, hold)
            u = sample_series(spec, fs, trajectory.n_samples)[0]
            return MethodOutput(u, held_periodic_state(model, spec, fs, hold), spec, hold)
        if start == "periodic":
            raise StickslipError(
                "internal_state='periodic' needs a periodic trajectory; use 'zero' for moves"
            )
        sol = HeldInverse.of(model, fs, hold).move(trajectory.y)  # type: ignore[arg-type]
        check_move_edges(
            model, trajectory.y, sol.u, hold=hold, what="exact inverse", tolerance=1e-6,
            post=False,
        )  # fmt: skip
        return MethodOutput(sol.u, sol.x0, None, hold)


def exact_inverse_blocks(
    model: ActuatorModel,
    blocks: Iterable[NDArray[np.float64]],
    sample_rate_hz: float,
    *,
    eta0: NDArray[np.float64] | None = None,
) -> Iterator[NDArray[np.float64]]:
    """Stream the exact inverse input block by block (state carried over between blocks).

    Each block is an array of rows y_d, y_d', ..., y_d^(r+1) (shape (>= r + 2, n_k)) of
    consecutive samples; the input samples of each block are yielded in turn, so an endless
    drive never has to be held in memory.

    Parameters
    ----------
    model
        A minimum-phase model of relative degree r >= 1.
    blocks
        Consecutive blocks of the trajectory's derivatives, each of shape (>= r + 2, n_k),
        time in s.
    sample_rate_hz
        The sample rate of the blocks.
    eta0
        Internal state at the first sample (default: zero, the actuator at rest when the
        trajectory starts at rest).

    Yields
    ------
    numpy.ndarray
        The input samples (model input unit) of each non-empty block.
    """
    plan = InversePlan.build(model, sample_rate_hz)
    eta = np.zeros(plan.form.n_internal) if eta0 is None else np.asarray(eta0, dtype=float)
    params, r = plan.stream_params, plan.form.r
    state = None if params is None else inverse_state(eta, r)  # carried in place
    last: NDArray[np.float64] | None = None
    for block in blocks:
        block = np.asarray(block, dtype=float)
        if block.shape[0] < plan.form.r + 2:
            raise StickslipError(
                f"each block needs derivatives up to order {plan.form.r + 1} "
                f"({plan.form.r + 2} rows), got {block.shape[0]}"
            )
        if block.shape[1] == 0:
            continue
        if params is not None and state is not None:
            u = inverse_stream(block[: r + 2], params, r, state)
        elif last is None:
            u, eta = plan.run(block, eta)
        else:
            u, eta = plan.run(np.hstack([last, block]), eta)
            u = u[1:]
        last = block[:, -1:]
        yield u
