"""scikit-learn baselines on the ensemble's splits, features and output transforms.

Each baseline is fitted on the rows the ensemble trained on (train + validation) in the
same standardised features, one regressor per output on the same standardised transformed
output z, and predicts the held-out rows:

- ``gaussian_process``: GaussianProcessRegressor, Constant × anisotropic RBF + White noise,
  normalize_y, L-BFGS-B limited to 100 iterations, on at most 600 rows (a seeded subset
  beyond that: exact GP cost grows as n³); its predictive std gives a 90 % coverage.
  `evaluate` fits it on the four objectives only: on 600 rows each output's fit costs
  minutes (13 outputs took 20 min on 2 loaded cores).
- ``hist_gradient_boosting``: HistGradientBoostingRegressor(max_iter=300, learning_rate=0.05,
  random_state=0); no predictive distribution (coverage90 null).
- ``knn``: KNeighborsRegressor(n_neighbors=5, weights="distance"); coverage90 null.
"""
from __future__ import annotations

import warnings

import numpy as np

from . import transforms as T

GP_MAX_ROWS = 600
NAMES = ("gaussian_process", "hist_gradient_boosting", "knn")
OBJECTIVES_ONLY = ("gaussian_process",)


def _gp_optimizer(obj_func, initial_theta, bounds):
    from scipy.optimize import minimize
    r = minimize(obj_func, initial_theta, method="L-BFGS-B", jac=True, bounds=bounds,
                 options={"maxiter": 100})
    return r.x, r.fun


def fit_predict(name: str, Xtr, Ztr, Xte, seed: int = 0, threads: int = 1):
    """(mean (N, K), std (N, K) or None) in z for the K columns of Ztr (OpenMP/BLAS pinned to
    `threads`: the fits are small and oversubscription makes them slower)."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=int(threads)):
        return _fit_predict(name, Xtr, Ztr, Xte, seed)


def _fit_predict(name, Xtr, Ztr, Xte, seed):
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from sklearn.neighbors import KNeighborsRegressor
    K = Ztr.shape[1]
    if name == "knn":
        k = min(5, len(Xtr))
        return KNeighborsRegressor(n_neighbors=k, weights="distance").fit(Xtr, Ztr).predict(Xte), None
    mean = np.zeros((len(Xte), K))
    if name == "hist_gradient_boosting":
        for j in range(K):
            m = HistGradientBoostingRegressor(max_iter=300, learning_rate=0.05, random_state=seed,
                                              min_samples_leaf=min(20, max(2, len(Xtr) // 10)))
            mean[:, j] = m.fit(Xtr, Ztr[:, j]).predict(Xte)
        return mean, None
    if name == "gaussian_process":
        if len(Xtr) > GP_MAX_ROWS:
            idx = np.random.default_rng(seed).choice(len(Xtr), GP_MAX_ROWS, replace=False)
            Xtr, Ztr = Xtr[idx], Ztr[idx]
        std = np.zeros_like(mean)
        F = Xtr.shape[1]
        for j in range(K):
            kern = (ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(F), (1e-2, 1e3))
                    + WhiteKernel(1e-2, (1e-6, 1.0)))
            gp = GaussianProcessRegressor(kern, normalize_y=True, optimizer=_gp_optimizer, random_state=seed)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gp.fit(Xtr, Ztr[:, j])
            mean[:, j], std[:, j] = gp.predict(Xte, return_std=True)
        return mean, std
    raise ValueError(f"unknown baseline {name!r}; allowed {', '.join(NAMES)}")
