"""exactmap's Gymnasium active-mapping environments (built on :mod:`ism`).

The environments, wrappers and their registration under the ``exactmap/`` namespace arrive
with the envs issue; this package exists so that the layering scripts -> agents -> envs -> ism
is fixed from the start.
"""
