"""FMU ``CanDrive``: the CAN proxy of the ergometer's drives, a CiA 402 drive pair in the ``MotorPlant``'s place."""

from types import MappingProxyType

from wcfmi.drive.slave import DriveSlave


class CanDrive(DriveSlave):
    """Speed commands, torque feed-forward and hand moments out over CAN; the drives' measured motion back."""

    display_units = MappingProxyType({"omega_cmd_L": "rpm", "omega_cmd_R": "rpm", "omega_L": "rpm", "omega_R": "rpm"})
    description = ("Ergometer drives over CAN (CiA 402, lockstep SYNC per step): the MotorPlant's connectors, "
                   "the real drive pair or the simulated one")
