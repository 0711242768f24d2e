"""Every physical and controller parameter of the flight simulation, with its unit, in one place.

All parameter sets are NamedTuples of floats (or small arrays), so they are JAX pytrees: changing a
value does not recompile the simulation. Only array shapes (number of samples, number of UAVs) and
the size of the latency buffer are static.

Frames: the board frame W of :mod:`jaxcalli` (x right, y up the board, z up; the writing pad is
horizontal, its surface at ``z = board_z``). The paper's attitude convention (roll right gives +y,
nose up gives -x, eq. 2) is a north-east-down style frame N; here ``N = P W`` with
``P = diag(1, -1, -1)`` (a half turn about x), see :mod:`jaxcalli.sim.rpt`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

__all__ = [
    "GRAVITY",
    "AxisRPT",
    "RPT_XY",
    "RPT_Z",
    "VehicleParams",
    "BrushParams",
    "SensingParams",
    "DisturbanceParams",
    "SimParams",
    "rpt_params",
    "default_sim_params",
]

GRAVITY = 9.81  # m/s^2, the value behind the paper's Gc (0.1019 = 1/9.81)


class AxisRPT(NamedTuple):
    """RPT parameters of one axis (eq. 8-9): epsilon (-), omega_n (rad/s), zeta (-), k_i (-)."""

    epsilon: float
    omega: float
    zeta: float
    ki: float


RPT_XY = AxisRPT(epsilon=1.0, omega=1.772, zeta=0.5, ki=0.2)  # paper, sec. 3, x and y axes
RPT_Z = AxisRPT(epsilon=1.0, omega=2.089, zeta=0.66, ki=0.23)  # paper, sec. 3, z axis


def rpt_params(xy: AxisRPT = RPT_XY, z: AxisRPT = RPT_Z) -> AxisRPT:
    """The three axes' RPT parameters stacked into one :class:`AxisRPT` of (3,) arrays (x, y, z)."""
    return AxisRPT(*(jnp.asarray([a, a, b], dtype=float) for a, b in zip(xy, z)))  # type: ignore[arg-type]  # arrays in the float fields


class VehicleParams(NamedTuple):
    """Quadrotor of about 1 kg, 40 cm motor to motor, 10-inch propellers (paper, sec. 1-2)."""

    mass: float = 1.0  # kg, airframe + battery + brush holder + brush
    thrust_per_throttle: float = 1.0 / 0.0334  # N per unit throttle: Gc's 0.0334 (throttle per m/s^2) at 1 kg
    max_throttle: float = 1.0  # -, throttle saturates in [0, max_throttle] (about 3 g of thrust)
    throttle_time_constant: float = 0.03  # s, first-order motor/ESC lag from throttle command to thrust
    attitude_bandwidth: float = 25.0  # rad/s, closed-loop roll/pitch inner loop (first order), PX4FMU
    max_tilt: float = 0.35  # rad, roll and pitch commands are clipped to this
    drag: float = 0.05  # N s/m, linear airframe drag per axis
    rotor_radius: float = 0.127  # m, 10-inch propeller
    ground_effect_min_height: float = 0.0635  # m, heights below this are clipped (z/R = 0.5, ratio 4/3)


class BrushParams(NamedTuple):
    """Brush on a linear bearing below the UAV, and its ink footprint (see :mod:`jaxcalli.sim.brush`)."""

    length: float = 0.30  # m, UAV centre of mass to the bristle tip, bearing at rest (brush hanging)
    mass: float = 0.01  # kg, brush and shaft: the part that slides in the bearing (included in VehicleParams.mass)
    bristle_stiffness: float = 50.0  # N/m, bristles pressed along the brush axis
    bearing_stiffness: float = 5.0  # N/m, light return spring of the bearing (free sliding is 0)
    travel: float = 0.03  # m, bearing travel; pressing the shaft further up is a fault
    stop_stiffness: float = 2000.0  # N/m, end stop of the bearing, felt only past the travel (fault)
    tip_width: float = 0.001  # m, ink width of the bristle tip just touching
    spread: float = 2.5  # -, ink width grows by 2 * spread per metre of bristle compression (bristles splay)
    max_width: float = 0.03  # m, width of the brush belly: the footprint never exceeds it
    friction: float = 0.15  # -, Coulomb coefficient of the wet bristles on paper
    friction_speed: float = 0.01  # m/s, friction is smoothed as v / sqrt(|v|^2 + friction_speed^2)


class SensingParams(NamedTuple):
    """Motion capture: position at a fixed rate with white noise and latency; alpha-beta estimator."""

    mocap_every: int = 2  # simulation steps per motion-capture sample (100 Hz at 200 Hz)
    latency_steps: int = 2  # simulation steps of latency (10 ms at 200 Hz); < LATENCY_BUFFER
    noise: float = 2e-4  # m, standard deviation of the position noise per axis
    alpha: float = 0.6  # -, estimator position gain per sample
    beta: float = 0.2  # -, estimator velocity gain per sample (times 1 / sample period)
    use_truth: float = 0.0  # -, 1.0 feeds the controller the true state (ideal sensing, for tests)
    predict_latency: float = 0.0  # -, 1.0: the controller uses p_est + v_est * latency (the estimate brought to now)
    plan_acceleration: float = 0.0  # -, 1.0: the estimator predicts with the planned acceleration (a known input)


class DisturbanceParams(NamedTuple):
    """Switches (1.0 on, 0.0 off) and sizes of the disturbances."""

    ground_effect: float = 1.0  # -, Cheeseman & Bennett (1955) thrust gain near the pad
    brush_friction: float = 1.0  # -, bristle friction on the board
    gust_std: float = 0.0  # m/s^2, standard deviation of the gust acceleration per axis (0: no wind)
    gust_time_constant: float = 1.0  # s, correlation time of the gusts (Ornstein-Uhlenbeck)
    steady_accel: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s^2, steady wind per axis in W


class SimParams(NamedTuple):
    """Everything :func:`jaxcalli.sim.simulate` needs besides the references."""

    vehicle: VehicleParams
    brush: BrushParams
    sensing: SensingParams
    disturbance: DisturbanceParams
    rpt: AxisRPT  # (3,) arrays, x, y, z
    contact_feedforward: float  # -, 1.0 adds -N(planned descent)/m to a_r,z (not in the paper; 0.0 is the paper)
    friction_feedforward: float  # -, 1.0 adds mu N(planned descent) v_plan/|v_plan| / m to a_r,xy (not in the paper)
    tilt_compensation: float  # -, 1.0 offsets the UAV reference along the planned thrust axis (not in the paper)
    board_z: float  # m, board surface height
    dt: float  # s, simulation and control step
    ground_effect_feedforward: float = 0.0  # -, 1.0 scales a_r,z for the ground effect at the planned height (not in the paper)


def default_sim_params(rate_hz: float = 200.0, board_z: float = 0.0) -> SimParams:
    """The nominal model: mocap noise and latency, ground effect and brush friction on, no wind."""
    return SimParams(
        vehicle=VehicleParams(),
        brush=BrushParams(),
        sensing=SensingParams(),
        disturbance=DisturbanceParams(),
        rpt=rpt_params(),
        contact_feedforward=0.0,
        friction_feedforward=0.0,
        tilt_compensation=0.0,
        board_z=float(board_z),
        dt=1.0 / float(rate_hz),
    )
