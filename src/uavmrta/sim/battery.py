"""Battery: integrates the propulsion power of N UAVs into energy used and state of charge.

An energy counter, not an electrochemical model: the paper's budgets B_k are energies (or
costs) and the supervision tool shows a percentage, so the battery holds a capacity in Wh and
counts what is drawn from it. Power is never given back (descent does not recharge), so the
energy used never decreases.

The load (`uavmrta.costs.power`) is the electrical power P at the pack's terminals. The pack gives
up more: its open-circuit voltage V_oc drives the current I through its internal resistance R,
P = V_oc I - R I^2, so I = (V_oc - sqrt(V_oc^2 - 4 R P)) / (2 R) and the energy drawn is
V_oc I = P + R I^2 per second. V_oc is the nominal voltage: the capacity in Wh is the rated
charge at that voltage. About 2 % in hover for the default 3S pack (15 A through 15 mOhm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from uavmrta.costs.power import drawn_power_w
from uavmrta.mission.airframe import LIPO_CELL_R0_OHM

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_J_PER_WH = 3600.0


class Battery:
    """Energy packs of N UAVs."""

    def __init__(
        self,
        n: int,
        capacity_wh: ArrayLike,
        initial_soc_percent: ArrayLike = 100.0,
        efficiency: float = 1.0,
        nominal_voltage_v: ArrayLike = 11.1,
        internal_resistance_ohm: ArrayLike = 0.0,
    ) -> None:
        """Create the packs.

        Args:
            n: number of UAVs.
            capacity_wh: usable capacity per pack, Wh, scalar or (n,) (e.g.
                `Airframe.battery_capacity_wh`).
            initial_soc_percent: state of charge at the start, %, scalar or (n,).
            efficiency: a further electrical efficiency in (0, 1] between the pack and the
                load (1 when the load is already electrical power, as `RotaryWingPower`'s is).
            nominal_voltage_v: the pack's open-circuit voltage V_oc, V, scalar or (n,).
            internal_resistance_ohm: the pack's internal resistance R, Ohm (0: no losses),
                scalar or (n,).
        """
        cap = np.broadcast_to(np.asarray(capacity_wh, dtype=float), (n,)).copy()
        volts = np.broadcast_to(np.asarray(nominal_voltage_v, dtype=float), (n,)).copy()
        ohms = np.broadcast_to(np.asarray(internal_resistance_ohm, dtype=float), (n,)).copy()
        soc0 = np.broadcast_to(np.asarray(initial_soc_percent, dtype=float), (n,)).copy()
        if np.any(cap <= 0.0):
            raise ValueError(f"battery capacity must be > 0 Wh, got {cap}")
        if np.any((soc0 < 0.0) | (soc0 > 100.0)):
            raise ValueError(f"initial state of charge must be in [0, 100] %, got {soc0}")
        if not 0.0 < efficiency <= 1.0:
            raise ValueError(f"efficiency must be in (0, 1], got {efficiency}")
        if not (np.all(volts > 0.0) and np.all(ohms >= 0.0)):
            raise ValueError(f"battery needs V_oc > 0 and R >= 0, got {volts} V, {ohms} Ohm")
        self.nominal_voltage_v: FloatArray = volts
        self.internal_resistance_ohm: FloatArray = ohms
        self.capacity_wh: FloatArray = cap
        self.efficiency = efficiency
        self._initial_wh = cap * soc0 / 100.0
        self.energy_used_j: FloatArray = np.zeros(n)

    @property
    def energy_used_wh(self) -> FloatArray:
        """Return the energy drawn since the start, Wh, (N,)."""
        return self.energy_used_j / _J_PER_WH

    @property
    def remaining_wh(self) -> FloatArray:
        """Return the energy left, Wh, (N,), floored at 0."""
        return np.maximum(self._initial_wh - self.energy_used_wh, 0.0)

    @property
    def soc_percent(self) -> FloatArray:
        """Return the state of charge, % of capacity, (N,), in [0, 100]."""
        return self.soc_percent_at(self.energy_used_j)

    def soc_percent_at(self, energy_used_j: FloatArray) -> FloatArray:
        """Return the state of charge, %, had the packs drawn ``energy_used_j`` (J, (..., N)):
        the flight loop's samples, taken between two calls from Python."""
        remaining_wh = np.maximum(self._initial_wh - energy_used_j / _J_PER_WH, 0.0)
        return np.asarray(100.0 * remaining_wh / self.capacity_wh)

    @property
    def initial_wh(self) -> FloatArray:
        """Return each pack's energy at the start, Wh (less what `drain` took), (N,)."""
        return self._initial_wh

    @property
    def depleted(self) -> BoolArray:
        """Return which packs are empty, (N,)."""
        return np.asarray(self.remaining_wh <= 0.0)

    def drain(self, i: int, percent: float) -> None:
        """Take ``percent`` % of pack i's capacity away at once (a cell failing, a reading
        that was wrong: a mission ``drain`` event), floored at empty. Energy drawn so far is
        unchanged: the loss is of charge, not work the motors did."""
        lost = self.capacity_wh[i] * percent / 100.0
        self._initial_wh[i] = max(self._initial_wh[i] - lost, float(self.energy_used_wh[i]))

    def update(self, power_w: ArrayLike, dt: float) -> FloatArray:
        """Draw ``power_w`` (W, (N,)) for ``dt`` s; return the energy of this step, J, (N,).

        Negative power (a descent computed by some other model) is counted as zero: nothing
        recharges the pack, so ``energy_used_j`` never decreases.
        """
        if dt < 0.0:
            raise ValueError(f"dt must be >= 0 s, got {dt}")
        p = np.asarray(power_w, dtype=float).reshape(-1)
        step = np.empty(p.shape[0])
        _drawn_power(
            p, self.efficiency, self.nominal_voltage_v, self.internal_resistance_ohm, dt, step
        )
        self.energy_used_j = self.energy_used_j + step
        return np.asarray(step, dtype=float)

    def drawn_power_w(self, load_w: ArrayLike) -> FloatArray:
        """Return the power the pack gives up, V_oc I, W, to deliver ``load_w`` at its terminals
        (`uavmrta.costs.power.drawn_power_w`, the same formula as `update`'s kernel).

        A scalar load is drawn from every pack (a result of shape (N,), or () for one pack).
        """
        p = np.asarray(load_w, dtype=float)
        shape = p.shape if p.ndim or self.capacity_wh.size > 1 else ()
        drawn = drawn_power_w(p, self.nominal_voltage_v, self.internal_resistance_ohm)
        return drawn.reshape(shape if shape == () else drawn.shape)


@njit(cache=True)
def _drawn_power(
    load_w: FloatArray,
    efficiency: float,
    volts: FloatArray,
    ohms: FloatArray,
    dt: float,
    out: FloatArray,
) -> None:  # pragma: no cover - compiled
    # `Battery.drawn_power_w` of max(load, 0) / efficiency, times dt, per pack, in place.
    for i in range(load_w.shape[0]):
        p = max(load_w[i], 0.0) / efficiency
        v, r = volts[i], ohms[i]
        if r == 0.0:
            out[i] = p * dt
        else:
            current = (v - math.sqrt(max(v * v - 4.0 * r * p, 0.0))) / (2.0 * r)
            out[i] = v * current * dt


# Open-circuit voltage of one LiPo cell against state of charge, 0 % to 100 % in steps of 10 %
# (5 % added where the curve bends). Illustrative values of the usual vendor discharge tables
# for LiCoO2 pouch cells (4.20 V full, ~3.3 V at the end of the usable capacity); shape, not a
# specific product, matters here.
LIPO_OCV_SOC_PERCENT = np.array(
    [0.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
)
LIPO_OCV_V = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.10, 4.20])


class VoltageMonitor:
    """The battery percentage a flight controller reports from the pack voltage, for N UAVs.

    Flight controllers (and the paper's supervision, fed by their telemetry) show a charge
    estimated from the terminal voltage. Under load the voltage sags: instantly through the
    internal resistance R0, and over tens of seconds as the cells polarise (an R1-C1 branch,
    the first-order Thevenin equivalent circuit). Like PX4 with its internal-resistance
    setting, the monitor adds R0 I back before reading the open-circuit curve, so only the
    polarisation shows: the reported percentage falls steeply in the first tens of seconds of
    load and then follows the true charge with an offset, the shape of the paper's Figure 3;
    ADC noise scatters the samples. The energy counter `Battery` stays the truth the analysis
    uses.

    Constants (illustrative of 5 Ah 20C LiPo packs, whose makers quote 2-5 mOhm per cell at
    1 kHz): 3S, R0 = 5 mOhm (`LIPO_CELL_R0_OHM`, the resistance whose losses `Battery` counts)
    and R1 = 4 mOhm per cell, tau = R1 C1 = 20 s; voltage noise 10 mV
    (1 sigma), the order of a flight controller's 12-bit ADC reading through a divider.
    """

    def __init__(
        self,
        n: int,
        rng: np.random.Generator,
        cells: ArrayLike = 3,
        r0_ohm_per_cell: float = LIPO_CELL_R0_OHM,
        r1_ohm_per_cell: float = 0.004,
        tau_s: float = 20.0,
        noise_v: float = 0.010,
        r0_ohm: ArrayLike | None = None,
    ) -> None:
        """Create the monitors of N packs of ``cells`` LiPo cells in series (scalar or (N,)).

        ``r0_ohm`` is each pack's ohmic resistance (None: ``cells * r0_ohm_per_cell``): the
        airframe's, so that the sag shown is that of the losses `Battery` counts.
        """
        self.rng = rng
        self.cells: FloatArray = np.broadcast_to(np.asarray(cells, dtype=float), (n,)).copy()
        self.r0: FloatArray = (
            self.cells * r0_ohm_per_cell
            if r0_ohm is None
            else np.broadcast_to(np.asarray(r0_ohm, dtype=float), (n,)).copy()
        )
        self.r1 = r1_ohm_per_cell * self.cells
        self.tau_s = tau_s
        self.noise_v = noise_v
        self.polarisation_v: FloatArray = np.zeros(n)
        self.voltage_v: FloatArray = self.cells * LIPO_OCV_V[-1]

    def open_circuit_v(self, soc_percent: ArrayLike) -> FloatArray:
        """Return the pack's open-circuit voltage at a state of charge, V."""
        soc = np.asarray(soc_percent, dtype=float)
        return np.asarray(self.cells * np.interp(soc, LIPO_OCV_SOC_PERCENT, LIPO_OCV_V))

    def update(self, power_w: ArrayLike, soc_percent: ArrayLike, dt: float) -> FloatArray:
        """Draw ``power_w`` (W, (N,)) at true charge ``soc_percent`` (%, (N,)) for ``dt`` s;
        return the reported charge, %, (N,), in [0, 100].

        The current is the electrical power over the terminal voltage of the previous step
        (a fixed point the step size makes exact enough); the polarisation relaxes toward
        R1 I with time constant tau.
        """
        reported, _ = self.update_many(
            np.asarray(power_w, dtype=float)[None], np.asarray(soc_percent)[None], [dt]
        )
        return reported[0]

    def update_many(
        self, power_w: FloatArray, soc_percent: FloatArray, dt: Sequence[float]
    ) -> tuple[FloatArray, FloatArray]:
        """Return `update`'s reported charges, %, and the voltages after each, V, (S, N) each,
        for S updates in turn: ``power_w`` and ``soc_percent`` (S, N), ``dt`` (S,) s.

        The same numbers as S calls of `update` (the noise is drawn in the same order), with
        the voltage curve read once for all: the batch simulator's compiled loop hands its
        samples over in blocks.
        """
        ocv = self.open_circuit_v(soc_percent)
        volts = np.empty_like(ocv)
        compensated = np.empty_like(ocv)
        noise = self.rng.normal(0.0, self.noise_v, ocv.shape)
        for k, interval in enumerate(dt):
            current = np.maximum(power_w[k], 0.0) / np.maximum(self.voltage_v, 1.0)
            decay = np.exp(-interval / self.tau_s)
            self.polarisation_v = self.polarisation_v * decay + self.r1 * current * (1.0 - decay)
            self.voltage_v = ocv[k] - self.r0 * current - self.polarisation_v
            volts[k] = self.voltage_v
            # The controller's load compensation on the noisy reading.
            compensated[k] = (self.voltage_v + noise[k]) + self.r0 * current
        reported = np.interp(compensated / self.cells, LIPO_OCV_V, LIPO_OCV_SOC_PERCENT)
        return np.asarray(np.clip(reported, 0.0, 100.0), dtype=float), volts
