"""sim: a Khepera robot in pybullet (never imports cgps)."""
