"""Controllers: the paper's feed-forward network as a torch module (:mod:`.network`, with its
safetensors file format) and the policies that drive the arm with it (:mod:`.controller`).

It imports :mod:`assistive_arm_gym.sim` and :mod:`assistive_arm_gym.util`, nothing above them; how a
controller is found in a run directory lives higher up, in :mod:`assistive_arm_gym.loading`.
"""
