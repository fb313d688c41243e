"""Judging controllers: rollouts of many policies over many tasks at once (:mod:`.evaluator`,
returning :mod:`.results`), the classical reference (:mod:`.reference`, :mod:`.planning`), the
paper's P1 / P2 check (:mod:`.paper_check`), front indicators (:mod:`.indicators`) and the task
profiles that pick a controller from a front (:mod:`.profiles`).

It imports the policy, simulation and util layers below it, never run directories or training.
"""
