"""Flight simulation: quadrotor with the paper's RPT outer loop, brush and board, ink, metrics.

Entry points: :func:`fly_files` (trajectory files in, ``<name>.flight.json``, ink PNG and figures
out), :func:`fly_trajectories` (``Trajectory`` objects), and the array core :func:`simulate` /
:func:`simulate_batch` (tip references sampled at the simulation rate, no planner needed).
"""

from .flight import (
    PAPER_LOOP as PAPER_LOOP,
    FlightOptions as FlightOptions,
    FlightResult as FlightResult,
    fly_files as fly_files,
    fly_references as fly_references,
    fly_trajectories as fly_trajectories,
    fly_trajectories_full as fly_trajectories_full,
    reference_from_trajectory as reference_from_trajectory,
    sim_params as sim_params,
)
from .params import (
    RPT_XY as RPT_XY,
    RPT_Z as RPT_Z,
    AxisRPT as AxisRPT,
    BrushParams as BrushParams,
    DisturbanceParams as DisturbanceParams,
    SensingParams as SensingParams,
    SimParams as SimParams,
    VehicleParams as VehicleParams,
    default_sim_params as default_sim_params,
)
from .rpt import closed_loop_matrix as closed_loop_matrix, error_poles as error_poles, rpt_gains as rpt_gains
from .simulate import Flight as Flight, Reference as Reference, simulate as simulate, simulate_batch as simulate_batch
