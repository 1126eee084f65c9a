"""Lifelong imitation learning (LIBERO's protocol): tasks learned stage after stage, and what was forgotten.

``metrics`` computes LIBERO's FWT, NBT and AUC from a run's success matrix; ``library`` is
LOTUS's growing library of skills (a new segment joins a skill or starts one, by its
silhouette); ``protocol`` says which tasks each stage learns and from how many
demonstrations; ``run`` trains and evaluates the stages, resuming where a run stopped.
"""
