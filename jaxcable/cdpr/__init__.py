"""Cable-driven parallel robots with sagging cables: model, equilibrium, calibration.

A ``CableRobot`` is a pytree (exit points, platform attachment points, cables,
platform mass and centre of mass, winch length offsets). A pose is a 6-vector: position
(m) and rotation vector (rad). ``wrench`` is the net force and moment (about the
platform origin) from all cables and gravity; ``equilibrium`` finds the pose where it
vanishes, differentiably; ``inverse_kinetostatics`` gives the lengths and tensions that
hold a pose with sagging cables, ``wrench_feasible_workspace`` where that is possible
within tension limits; ``calibrate`` fits robot parameters to measured poses.
Every function takes ``cable_model="irvine"`` (sagging elastic cables, the default) or
``"straight"`` (straight massless springs) as a static option.
"""

from . import examples as examples
from ._calibration import CalibrationHistory as CalibrationHistory
from ._calibration import calibrate as calibrate
from ._calibration import calibration_residuals as calibration_residuals
from ._calibration import pose_linearisation as pose_linearisation
from ._calibration import pose_weights as pose_weights
from ._equilibrium import Equilibrium as Equilibrium
from ._equilibrium import default_equilibrium_tol as default_equilibrium_tol
from ._equilibrium import equilibrium as equilibrium
from ._equilibrium import platform_stiffness as platform_stiffness
from ._equilibrium import scaled_wrench as scaled_wrench
from ._inverse import InverseSolution as InverseSolution
from ._inverse import inverse_kinetostatics as inverse_kinetostatics
from ._pulley import PulleyGeometry as PulleyGeometry
from ._pulley import Pulleys as Pulleys
from ._pulley import pulley_geometry as pulley_geometry
from ._robot import CABLE_MODELS as CABLE_MODELS
from ._robot import CableRobot as CableRobot
from ._robot import cable_forces as cable_forces
from ._robot import cable_tensions as cable_tensions
from ._robot import lengths_for_tensions as lengths_for_tensions
from ._robot import rotation_matrix as rotation_matrix
from ._robot import tension_distribution as tension_distribution
from ._robot import wrench as wrench
from ._workspace import Workspace as Workspace
from ._workspace import wrench_feasible_workspace as wrench_feasible_workspace
