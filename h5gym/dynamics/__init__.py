"""The pure core: rigid-body quantities of a humanoid over whole trajectories (numpy in, numpy out).

Nothing here touches a simulator or a file; everything else in h5gym is built on it.
"""
