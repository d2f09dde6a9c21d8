"""The real drive over CAN: a CiA 402 drive pair in the motor plant's place, and a simulated one to test it.

- :mod:`wcfmi.drive.client`: :class:`~wcfmi.drive.client.DriveClient`, the drive component with the
  connectors of :class:`~wcfmi.models.motor.MotorPlant` and its safety supervisor.
- :mod:`wcfmi.drive.plant`: the client as the ergometer's ``plant`` component.
- :mod:`wcfmi.drive.slave`: the base of the ``CanDrive`` FMU (the CAN proxy), over the client.
- :mod:`wcfmi.drive.sim`: the simulated drive (``wcfmi drive-sim`` runs it in a process of its own).
- :mod:`wcfmi.drive.feedback`: feedback decoding, live and from a BLF log.

Importing this package imports neither python-can nor canopen; its modules do.
"""
