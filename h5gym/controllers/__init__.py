"""Balance controllers of the H5 environments, one interface, chosen by name.

========================= ===================================================================
name                      controller
========================= ===================================================================
``"torso_compliance"``    the paper's online torso-position compliance (section 4.4), default
``"dcm"``                 a LIPM stabilizer: DCM feedback, ZMP distribution, foot damping,
                          foot force difference control and the torso admittance
``"online"``              the generator re-run over a receding horizon from the measured
                          state, with step adjustment, over a base controller (``"dcm"``)
``None``                  bare playback: the plan's joint targets (plus the agent's action)
========================= ===================================================================

``gymnasium.make("H5Walk-v0", controller="torso_compliance", controller_gains={...})``; a new
controller is a class with the :class:`Controller` methods, registered with
:func:`register_controller`.
"""

from h5gym.controllers import dcm, torso_compliance
from h5gym.controllers.base import Command, Controller, controller_names, make_controller, register_controller
from h5gym.controllers.dcm import DcmGains, DcmStabilizer
from h5gym.controllers.online import OnlineGains, OnlineReequilibration
from h5gym.controllers.torso_compliance import (
    DEFAULT_GAINS,
    TorsoComplianceController,
    TorsoComplianceGains,
)

register_controller(TorsoComplianceController.name, TorsoComplianceController)
register_controller(DcmStabilizer.name, DcmStabilizer)
register_controller(OnlineReequilibration.name, OnlineReequilibration)

#: The default controller of the registered environments.
DEFAULT_CONTROLLER = TorsoComplianceController.name
#: Per controller name, the gains ``scripts/tune_controller.py`` searches and their ranges (low,
#: high), each defined next to its controller's gains.
TUNABLE_GAINS: dict[str, dict[str, tuple[float, float]]] = {
    TorsoComplianceController.name: torso_compliance.TUNABLE,
    DcmStabilizer.name: dcm.TUNABLE,
}

__all__ = [
    "CONTROLLER_NAMES",
    "DEFAULT_CONTROLLER",
    "DEFAULT_GAINS",
    "TUNABLE_GAINS",
    "Command",
    "Controller",
    "DcmGains",
    "DcmStabilizer",
    "OnlineGains",
    "OnlineReequilibration",
    "TorsoComplianceController",
    "TorsoComplianceGains",
    "controller_names",
    "make_controller",
    "register_controller",
]

#: The names ``controller=`` takes besides None (controllers registered by other code add to
#: :func:`controller_names`, not to this tuple).
CONTROLLER_NAMES: tuple[str, ...] = controller_names()
