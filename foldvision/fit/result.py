"""The result object every fit returns (modelled on scipy's OptimizeResult / solve_bvp)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class FitResult:
    """One fitted parameter.

    ``status`` is ``"ok"`` (a two-sided interval), ``"lower_bound"`` / ``"upper_bound"``
    (the data bound the parameter on one side only: ``estimate`` is None and the open side
    of ``ci`` is infinite), ``"no_data"`` or ``"failed"``. ``success`` is True for ``"ok"``
    only. ``ci_method`` names how the interval was made ("profile likelihood", "bootstrap").
    """

    name: str
    estimate: float | None
    ci: tuple[float, float] | None
    ci_level: float
    ci_method: str
    status: str
    message: str
    n: int
    details: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == "ok"

    @property
    def err(self) -> float | None:
        """Half the interval's width (a one-sigma-like size for tables), None if one-sided."""
        if self.ci is None or not all(math.isfinite(v) for v in self.ci):
            return None
        return 0.5 * (self.ci[1] - self.ci[0])

    def contains(self, value: float) -> bool | None:
        """Whether ``value`` lies in the interval (None when there is no interval)."""
        if self.ci is None:
            return None
        return bool(self.ci[0] <= value <= self.ci[1])

    def as_dict(self) -> dict:
        return {"name": self.name, "estimate": self.estimate,
                "ci": None if self.ci is None else [float(self.ci[0]), float(self.ci[1])],
                "ci_level": self.ci_level, "ci_method": self.ci_method, "status": self.status,
                "success": self.success, "message": self.message, "n": self.n,
                "details": self.details}

    def describe(self, fmt: str = ".4g") -> str:
        """One line: 'mu = 0.281 [0.275, 0.287] (95% profile likelihood, n = 4)'."""
        pct = f"{100 * self.ci_level:.0f}%"
        if self.status == "ok":
            return (f"{self.name} = {self.estimate:{fmt}} [{self.ci[0]:{fmt}}, {self.ci[1]:{fmt}}] "
                    f"({pct} {self.ci_method}, n = {self.n})")
        if self.status == "lower_bound":
            return f"{self.name} > {self.ci[0]:{fmt}} ({pct} {self.ci_method}, n = {self.n}): {self.message}"
        if self.status == "upper_bound":
            return f"{self.name} < {self.ci[1]:{fmt}} ({pct} {self.ci_method}, n = {self.n}): {self.message}"
        return f"{self.name}: {self.status}: {self.message}"
