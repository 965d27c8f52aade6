"""Teleoperated palpation with force feedback (thesis chapter 6): master, channel, slave.

One concept per module:

- :mod:`~tissuesim.teleop.device`: the MTM-like haptic device (force limit, resolution,
  1-DoF along the shaft or 3-DoF);
- :mod:`~tissuesim.teleop.scaling`: depth and force scaling, the workspace clutch;
- :mod:`~tissuesim.teleop.operator`: the operator's hand following a palpation intent;
- :mod:`~tissuesim.teleop.channel`: delay, jitter and loss, each direction, seeded;
- :mod:`~tissuesim.teleop.architectures`: direct, model-mediated, passive (TDPA);
- :mod:`~tissuesim.teleop.passivity`: the passivity observer's energy bookkeeping;
- :mod:`~tissuesim.teleop.contact`, :mod:`~tissuesim.teleop.polytopic`: a lumped element
  under the tool, and the same rendered through its TP model;
- :mod:`~tissuesim.teleop.slave`: the sensor's resolution and the lumped slave;
- :mod:`~tissuesim.teleop.loop`: the 1 kHz loop and its trace;
- :mod:`~tissuesim.teleop.experiment`: a configured palpation, lumped or on the MuJoCo PSM;
- :mod:`~tissuesim.teleop.stability`: stable, passive, transparent; delay sweeps;
- :mod:`~tissuesim.teleop.crtk`: the simulated PSM with CRTK names;
- :mod:`~tissuesim.teleop.limits`: where the slave may go, whatever the master asks;
- :mod:`~tissuesim.teleop.packets`, :mod:`~tissuesim.teleop.bridge`: the UDP bridge, its
  binary wire format; :mod:`~tissuesim.teleop.streamer`: the dVRK socket streamer's JSON;
  :mod:`~tissuesim.teleop.sequence`: which command sequence numbers it takes;
  :mod:`~tissuesim.teleop.pacer`: its loops held to the wall clock;
  :mod:`~tissuesim.teleop.psm_service`: the PSM it serves (``tissuesim serve``);
  :mod:`~tissuesim.teleop.udp_master`: an external master (``--operator udp``);
  :mod:`~tissuesim.teleop.bridge_client`: a client;
- :mod:`~tissuesim.teleop.study`: the Phase I / II matching study, simulated.

docs/teleop.md describes the architectures, the bridge's packets and what it trusts.
"""

from tissuesim.teleop.architectures import ARCHITECTURES, make
from tissuesim.teleop.channel import Channel, ChannelSpec, channel_pair
from tissuesim.teleop.device import Device, DeviceSpec
from tissuesim.teleop.experiment import Setup, run_scene
from tissuesim.teleop.loop import Teleoperation, Trace, run_lumped
from tissuesim.teleop.operator import Hand, Intent, Operator
from tissuesim.teleop.scaling import Clutch, Scaling
from tissuesim.teleop.stability import Assessment, assess, delay_sweep, margin

__all__ = [
    "ARCHITECTURES",
    "Assessment",
    "Channel",
    "ChannelSpec",
    "Clutch",
    "Device",
    "DeviceSpec",
    "Hand",
    "Intent",
    "Operator",
    "Scaling",
    "Setup",
    "Teleoperation",
    "Trace",
    "assess",
    "channel_pair",
    "delay_sweep",
    "make",
    "margin",
    "run_lumped",
    "run_scene",
]
