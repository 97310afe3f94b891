"""Analysis of what a run did, as pure functions of recorded signals (numpy only, no I/O, no controller).

:mod:`~amosctl.analysis.phase` holds the swing-onset phase definition shared by the open-loop pattern
(``amosctl cpg``) and the measured one; :mod:`~amosctl.analysis.gait` turns foot contacts into duty
factors, stride periods, phases and a gait label (the gait diagrams of the paper's Figures 4 and A3).
"""
