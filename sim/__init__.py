"""digsite's simulator: terrain with conserved soil, excavators, sensors and trucks (pure numpy).

Entry points: ``sim.world.World`` (clock, soil budget, checkpoints), ``sim.machine.SimMachine``
(the ``skills.machine_port.Machine`` port), ``sim.terrain.Terrain``, ``sim.truck.TruckSpec`` /
``SimTruck``, ``sim.lidar.LidarConfig``, and ``sim.scripted`` (a fixture dig-dump cycle and the
demo scenario). ``docs/simulator.md`` and ``docs/soil-model.md`` describe the models.
"""
