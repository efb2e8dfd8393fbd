"""VISTA-Plan and the exploration baselines."""
