"""Multi-population NSGA-II over FFNN controller weights (the paper's section 4).

``problem`` is the vectorised pymoo problem and its worker processes; ``operators`` one island's
pymoo algorithm and operations, ``search_settings`` how the islands search, ``archive`` the global
front, ``push`` the CMA-ES end push (an object the search holds and asks), ``islands`` the search
driving them all (and its checkpoint); ``train_config`` a training run's settings and presets,
``run`` the run itself (run directory, loop, report); ``ray_backend`` the islands as Ray actors,
``sweep`` one run per seed.
"""
