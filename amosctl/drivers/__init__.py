"""Bodies behind one contract (:mod:`amosctl.drivers.base`): the MuJoCo simulator, the MBoard over a
serial port, and the replay of a recorded log."""
