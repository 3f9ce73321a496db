"""Type stubs of the native module qp_core._qp_core (used by qp_core)."""

from typing import List, Optional, Tuple

import numpy as np

class QpError(ValueError): ...

Answer = Tuple[
    str,
    Optional[np.ndarray],
    float,
    int,
    int,
    str,
    float,
    Optional[np.ndarray],
    Optional[np.ndarray],
    Optional[np.ndarray],
]

class NativeSolver:
    def __init__(
        self,
        p: np.ndarray,
        q: np.ndarray,
        g: Optional[np.ndarray],
        h: Optional[np.ndarray],
        a: Optional[np.ndarray],
        b: Optional[np.ndarray],
        lb: Optional[np.ndarray],
        ub: Optional[np.ndarray],
        mode: str,
        backend: Optional[str],
        max_iter: Optional[int],
        time_budget: Optional[float],
        feas_tol: float,
        dual_tol: float,
    ) -> None: ...
    @property
    def setup_time(self) -> float: ...
    @property
    def layout(self) -> Tuple[int, int, int, bool]: ...
    @property
    def backend(self) -> str: ...
    def set_settings(
        self,
        mode: str,
        max_iter: Optional[int],
        time_budget: Optional[float],
        feas_tol: float,
        dual_tol: float,
    ) -> None: ...
    def solve(self) -> Answer: ...
    def solve_warm(self, x0: np.ndarray) -> Answer: ...
    def get_working_set(self) -> List[Tuple[int, str]]: ...
    def set_working_set(self, pairs: List[Tuple[int, str]]) -> None: ...
    def set_q(self, q: np.ndarray) -> None: ...
    def set_row_bounds(self, h: Optional[np.ndarray] = None, b: Optional[np.ndarray] = None) -> None: ...
    def set_box(self, lb: np.ndarray, ub: np.ndarray) -> None: ...
    def set_matrices(
        self,
        p: Optional[np.ndarray] = None,
        g: Optional[np.ndarray] = None,
        a: Optional[np.ndarray] = None,
    ) -> None: ...

class OneShotSolver:
    def __init__(
        self,
        p: np.ndarray,
        q: np.ndarray,
        g: Optional[np.ndarray],
        h: Optional[np.ndarray],
        a: Optional[np.ndarray],
        b: Optional[np.ndarray],
        lb: Optional[np.ndarray],
        ub: Optional[np.ndarray],
        mode: str,
        max_iter: Optional[int],
        time_budget: Optional[float],
        feas_tol: float,
        dual_tol: float,
    ) -> None: ...
    @property
    def setup_time(self) -> float: ...
    @property
    def backend(self) -> str: ...
    def solve(self) -> Answer: ...
    def solve_warm(self, x0: np.ndarray) -> Answer: ...
