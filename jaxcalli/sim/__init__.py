"""Flight simulation: quadrotor with the paper's RPT outer loop, brush and board, ink, metrics.

Entry points: :func:`fly_files` (trajectory files in, ``<name>.flight.json``, ink PNG and figures
out), :func:`fly_trajectories` (``Trajectory`` objects), and the array core :func:`simulate` /
:func:`simulate_batch` (tip references sampled at the simulation rate, no planner needed).
"""

from .flight import PAPER_LOOP as PAPER_LOOP
from .flight import FlightOptions as FlightOptions
from .flight import FlightResult as FlightResult
from .flight import fly_files as fly_files
from .flight import fly_references as fly_references
from .flight import fly_trajectories as fly_trajectories
from .flight import fly_trajectories_full as fly_trajectories_full
from .flight import reference_from_trajectory as reference_from_trajectory
from .flight import sim_params as sim_params
from .params import RPT_XY as RPT_XY
from .params import RPT_Z as RPT_Z
from .params import AxisRPT as AxisRPT
from .params import BrushParams as BrushParams
from .params import DisturbanceParams as DisturbanceParams
from .params import SensingParams as SensingParams
from .params import SimParams as SimParams
from .params import VehicleParams as VehicleParams
from .params import default_sim_params as default_sim_params
from .rpt import closed_loop_matrix as closed_loop_matrix
from .rpt import error_poles as error_poles
from .rpt import rpt_gains as rpt_gains
from .simulate import Flight as Flight
from .simulate import Reference as Reference
from .simulate import simulate as simulate
from .simulate import simulate_batch as simulate_batch
