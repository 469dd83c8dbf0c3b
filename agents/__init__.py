"""exactmap's exploration policies: frontier and information-gain planners, SB3 baselines.

The policies arrive with the agents issue; this package exists so that the layering
scripts -> agents -> envs -> ism is fixed from the start.
"""
