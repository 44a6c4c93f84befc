"""cgps: compiling genetic programming for on-line robot behaviour.

After Olmer, Nordin and Banzhaf, "Evolving real-time behavioral modules for
a robot with GP": linear programs of ADD SUB MUL SHL SHR XOR OR AND that run
as x86-64 machine code, evolved on-line by steady-state tournaments.
"""

from .machine.backends import Batch, CompiledProgram, available_backends, compile, compile_many
from .machine.cases import Cases
from .machine.native import BackendUnavailable
from .gp.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .gp.fit import FitResult, fit
from .gp.population import GPConfig, Individual, Population, TournamentResult
from .machine.program import Program

# The simulated Khepera's gymnasium ids (cgps/KheperaAvoid-v0, ...), by entry-point
# strings: pybullet is loaded by gym.make, not here.
from cgps_sim.registration import register_envs as _register_envs

_register_envs()

__version__ = "0.1.0"

__all__ = ["Program", "compile", "compile_many", "Batch", "Cases", "available_backends",
           "CompiledProgram", "BackendUnavailable",
           "GPConfig", "Individual", "Population", "TournamentResult", "fit", "FitResult",
           "save_checkpoint", "load_checkpoint", "CheckpointError", "__version__"]
