"""Running Drake diagrams: the two-UAV encounter, single-UAV tracking, replays, diagram pictures
and the executors that run many of them.
"""
