"""Observers of a run (``executive.session.RunObserver``): the outside world's view of it.

``recording.RecordingObserver`` writes the run as MCAP (ROS 2 messages, ``--record``),
``telemetry.MavlinkObserver`` makes the excavator and its trucks MAVLink systems that a ground
station can pause, resume and emergency-stop (``--mavlink``), ``fleet`` does both for
``digsite fleet simulate``, and ``options`` turns the command-line flags into observers.
Every adapter library (mcap, pymavlink) is imported lazily, when an observer starts.
"""
