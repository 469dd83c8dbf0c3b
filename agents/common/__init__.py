"""What every room of :mod:`agents` saves and runs through: atomic files, interruption, run
records, thread limits and the Ray connection. Imports no torch, SB3 or Ray.
"""
