"""DAQ driver for the ETH low-cost INS sensor board: NI-DAQmx source and a simulated sensor board,
publishing sensor_msgs/Imu and sensor_msgs/Temperature.

The board model (:mod:`.board`, from ``config/board_eth2000.yaml``) converts between volts, ADC
ticks and SI in ``imu_link``; a source (:class:`DaqSource`: :class:`SimSource` — the simulated
board, :class:`SimBoard`, with its signal chain, sensor errors and :class:`TemperatureProfile` —
or the NI-DAQmx source) delivers blocks of the seven channels with sample-clock stamps;
``daq_node`` (the only module that imports rclpy) publishes them within its latency budget.

Vocabulary: ``t_ns`` sample-clock stamps (integer ns, ``t0_ns + n / rate_hz``), ``volts`` the
seven analog inputs in channel order (ax, ay, az, wx, wy, wz, T), ``ticks`` 12-bit ADC codes;
SI units in ``imu_link`` (x forward, y left, z up): m/s², rad/s, °C.
"""

from __future__ import annotations

from ins_common.lazy import lazy_exports

_EXPORTS = {
    "Board": "ins_daq_driver.board", "load_board": "ins_daq_driver.board",
    "parse_board": "ins_daq_driver.board", "DaqSource": "ins_daq_driver.source",
    "DaqBlock": "ins_daq_driver.source", "SimSource": "ins_daq_driver.sim_source",
    "SimBoard": "ins_daq_driver.sim_source",
    "TemperatureProfile": "ins_daq_driver.sim_source",
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
