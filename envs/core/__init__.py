"""The simulator core that the single env and the vector env are shells over.

- :mod:`envs.core.state`: the episode state of N slots, every array a step reads or writes;
- :mod:`envs.core.step`: one step of the slots as numba kernels, and their fixed arguments;
- :mod:`envs.core.episodes`: where episodes come from, the spaces, the decoding of actions, the
  observation, info and frame of a slot.
"""
