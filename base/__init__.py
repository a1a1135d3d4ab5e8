"""digsite's base vocabulary: errors, task and plan types, geometry, validation helpers.

It imports nothing else of digsite; every other layer may import it.
"""
