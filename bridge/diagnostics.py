"""Energy ledger of a coupled run: kinetic, self and cross potential, kick work.

For a two-way coupled, conservative set of systems the total
E = sum K_s + sum W_s + sum_{pairs} W_ab is conserved to the splitting's
order (Fujii et al. 2007, PASJ 59, 1095, eq. 11 for the bridge Hamiltonian
H = H_A + H_B + H_int). ``kick_work`` is the cumulative kinetic energy the
coupling kicks gave each system, sum m (v . dv + dv^2 / 2); for a closed
pair it must balance the change of the cross potential.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["EnergyReport"]


@dataclass
class EnergyReport:
    """Energies at one synchronised time, in the bridge's code units."""

    time: float
    kinetic: dict[str, float] = field(default_factory=dict)
    potential: dict[str, float] = field(default_factory=dict)
    cross: dict[tuple[str, str], float] = field(default_factory=dict)
    kick_work: dict[str, float] = field(default_factory=dict)

    @property
    def total(self) -> float:
        return sum(self.kinetic.values()) + sum(self.potential.values()) + sum(self.cross.values())

    def table(self) -> str:
        """A plain-text table of the ledger."""
        rows = [f"{'term':<34}{'energy':>16}"]
        rows += [f"{'kinetic ' + k:<34}{v:>16.9g}" for k, v in self.kinetic.items()]
        rows += [f"{'potential ' + k:<34}{v:>16.9g}" for k, v in self.potential.items()]
        rows += [f"{'cross ' + a + '-' + b:<34}{v:>16.9g}" for (a, b), v in self.cross.items()]
        rows += [f"{'kick work ' + k:<34}{v:>16.9g}" for k, v in self.kick_work.items()]
        rows.append(f"{'total':<34}{self.total:>16.9g}")
        return "\n".join(rows)
