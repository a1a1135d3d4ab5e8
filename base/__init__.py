"""digsite's base vocabulary: errors, task and plan types, geometry, grids, validation helpers.

It imports nothing else of digsite; every other layer may import it.
"""
