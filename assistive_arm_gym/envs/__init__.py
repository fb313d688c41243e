"""``AssistiveArmReach-v0`` over the simulation core: the single env, the Gymnasium vector env
and the lane state they share with SB3's ``ReachVecEnv``."""
