"""The pure core: configuration, encounter geometry, maneuvers, minimum snap, exact separation,
detection range, the policies (network, ORCA rule) and their files. numpy and scipy only, no Drake.
"""
