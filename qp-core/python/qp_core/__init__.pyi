"""Type stubs of qp_core (see the module docstring: ``help(qp_core)``)."""

from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt
import qpsolvers

ArrayLike = Union[npt.ArrayLike, Any]  # numpy arrays, or scipy.sparse matrices for P, G, A
Mode = Literal["exact", "add_only"]
Backend = Literal["cholesky", "gram_schmidt", "gram"]
Side = Literal["lower", "upper", "equal"]

SETTINGS: Dict[str, Any]
__version__: str

class QpError(ValueError):
    """Invalid problem data, settings or warm start; the message names the field."""

def solve_qp(
    P: ArrayLike,
    q: ArrayLike,
    G: Optional[ArrayLike] = None,
    h: Optional[ArrayLike] = None,
    A: Optional[ArrayLike] = None,
    b: Optional[ArrayLike] = None,
    lb: Optional[ArrayLike] = None,
    ub: Optional[ArrayLike] = None,
    initvals: Optional[ArrayLike] = None,
    verbose: bool = False,
    *,
    mode: Mode = "exact",
    backend: Optional[Backend] = None,
    max_iter: Optional[int] = None,
    time_budget: Optional[float] = None,
    feas_tol: float = 1e-9,
    dual_tol: float = 1e-9,
) -> Optional[np.ndarray]:
    """Solve min 1/2 x'Px + q'x s.t. Gx <= h, Ax = b, lb <= x <= ub; x or None."""

def solve_problem(
    problem: qpsolvers.Problem,
    initvals: Optional[ArrayLike] = None,
    verbose: bool = False,
    *,
    mode: Mode = "exact",
    backend: Optional[Backend] = None,
    max_iter: Optional[int] = None,
    time_budget: Optional[float] = None,
    feas_tol: float = 1e-9,
    dual_tol: float = 1e-9,
) -> qpsolvers.Solution:
    """Solve a qpsolvers.Problem; a qpsolvers.Solution with x, z, y, z_box, extras."""

def register() -> None:
    """Make solver="qp_core" available in qpsolvers (idempotent)."""

class Solver:
    """A persistent solver for a sequence of QPs of fixed shapes."""

    solution: Optional[qpsolvers.Solution]

    def __init__(
        self,
        P: ArrayLike,
        q: ArrayLike,
        G: Optional[ArrayLike] = None,
        h: Optional[ArrayLike] = None,
        A: Optional[ArrayLike] = None,
        b: Optional[ArrayLike] = None,
        lb: Optional[ArrayLike] = None,
        ub: Optional[ArrayLike] = None,
        *,
        mode: Mode = "exact",
        backend: Optional[Backend] = None,
        max_iter: Optional[int] = None,
        time_budget: Optional[float] = None,
        feas_tol: float = 1e-9,
        dual_tol: float = 1e-9,
    ) -> None: ...
    @property
    def problem(self) -> qpsolvers.Problem:
        """The current QP."""
    @property
    def n(self) -> int:
        """Number of variables."""
    @property
    def backend(self) -> Backend:
        """The range-space backend in use."""
    @property
    def setup_time(self) -> float:
        """Seconds the last (re)build of the native solver took."""
    def set_settings(
        self,
        *,
        mode: Mode = "exact",
        backend: Optional[Backend] = None,
        max_iter: Optional[int] = None,
        time_budget: Optional[float] = None,
        feas_tol: float = 1e-9,
        dual_tol: float = 1e-9,
    ) -> None:
        """Replace the settings (the backend is fixed at construction)."""
    def update(
        self,
        P: Optional[ArrayLike] = None,
        q: Optional[ArrayLike] = None,
        G: Optional[ArrayLike] = None,
        h: Optional[ArrayLike] = None,
        A: Optional[ArrayLike] = None,
        b: Optional[ArrayLike] = None,
        lb: Optional[ArrayLike] = None,
        ub: Optional[ArrayLike] = None,
    ) -> None:
        """Replace some of the data (same shapes); None keeps the current value."""
    def solve(
        self,
        warm: bool = True,
        initvals: Optional[ArrayLike] = None,
        verbose: bool = False,
    ) -> qpsolvers.Solution:
        """Solve, warm-started from the last answer by default."""
    @property
    def working_set(self) -> List[Tuple[int, Side]]:
        """(row, side) pairs; rows numbered G, then A, then the box."""
    @working_set.setter
    def working_set(self, pairs: Sequence[Tuple[int, Side]]) -> None: ...
