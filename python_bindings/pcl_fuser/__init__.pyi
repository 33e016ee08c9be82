from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class Edge:
    i: int
    j: int
    T_ij: npt.NDArray[np.float64]
    information: npt.NDArray[np.float64]
    score: float
    fitness: float
    rmse: float
    accepted: bool
    def __init__(self, i: int, j: int, T_ij: npt.NDArray[np.float64],
                 information: npt.NDArray[np.float64], score: float, fitness: float,
                 rmse: float, accepted: bool) -> None: ...

class Result:
    poses: npt.NDArray[np.float64]
    registered: npt.NDArray[np.bool_]
    converged: bool
    fitness: npt.NDArray[np.float64]
    edges: List[Edge]
    information: Dict[Tuple[int, int], npt.NDArray[np.float64]]
    num_pairs: int
    seconds: float
    warnings: List[str]
    def relative_pose(self, i: int, j: int) -> npt.NDArray[np.float64]: ...

class Registration:
    def __init__(self, method: str = ..., reference: int = ..., voxel_size: Optional[float] = ...,
                 threads: Optional[int] = ..., model: Optional[str] = ...,
                 surrogate: Optional[str] = ...,
                 progress: Optional[Callable[[str, float], Any]] = ..., **more: Any) -> None: ...
    @property
    def method(self) -> str: ...
    def register(self, clouds: Sequence[npt.ArrayLike],
                 initial_poses: Optional[npt.ArrayLike] = ...) -> Result: ...

def register(clouds: Sequence[npt.ArrayLike], method: str = ..., reference: int = ...,
             voxel_size: Optional[float] = ..., threads: Optional[int] = ...,
             model: Optional[str] = ..., surrogate: Optional[str] = ...,
             initial_poses: Optional[npt.ArrayLike] = ..., **more: Any) -> Result: ...
def available_methods() -> List[str]: ...
def default_model_path(role: str = ...) -> str: ...
def load_cloud(path: str) -> npt.NDArray[np.float32]: ...
def read_ply(path: str) -> npt.NDArray[np.float32]: ...
def write_ply(path: str, points: npt.ArrayLike) -> None: ...
def load_scan_folder(path: str) -> Tuple[List[str], List[npt.NDArray[np.float32]]]: ...
def read_poses(path: str) -> Tuple[List[str], npt.NDArray[np.float64]]: ...
def read_pose_graph(path: str) -> Tuple[npt.NDArray[np.float64], List[Edge]]: ...
def write_poses(path: str, names: Sequence[str], poses: npt.ArrayLike,
                edges: Optional[Sequence[Edge]] = ...) -> None: ...
def evaluate(pred_poses: npt.ArrayLike, gt_poses: npt.ArrayLike,
             clouds: Optional[Sequence[npt.ArrayLike]] = ...) -> Dict[str, Any]: ...
def read_tum(path: str) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def write_tum(path: str, poses: npt.ArrayLike, timestamps: Optional[Sequence[float]] = ...) -> None: ...
