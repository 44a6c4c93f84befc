"""Set-up that several test files share (imported as ``helpers``, like ``fake_env``)."""
import numpy as np

from cgps import available_backends
from cgps.gp.population import GPConfig
from cgps.robot import behaviours as B
from cgps.robot.learners.memory import MODEL_GP, MemoryConfig

#: The scalar JIT where this machine has it, else the reference interpreter.
BACKEND = "auto" if "jit" in available_backends() else "python"


def memory_config(**kw) -> MemoryConfig:
    """A memory learner's config for tests: small model populations (16) on BACKEND, five
    tournaments per step unless ``tournaments_per_step`` says otherwise."""
    kw.setdefault("gp", GPConfig(**dict(MODEL_GP.to_dict(), size=16, backend=BACKEND,
                                        init_length=(2, 12))))
    kw.setdefault("tournaments_per_step", 5)
    return MemoryConfig(**kw)


def light_frame(amb, prox=(0,) * 8) -> np.ndarray:
    """A sensor frame with these ambient and proximity readings, the rest 0."""
    f = np.zeros(B.FRAME_SIZE, dtype=np.int32)
    f[B.AMB] = amb
    f[B.PROX] = prox
    return f
