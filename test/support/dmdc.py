"""DMDc test data and the textbook reference model, shared by the batch, randomized and
streaming DMDc tests and the session's."""

import numpy as np


def svd_reference(X, U, p, r):
    """Proctor et al. (2016), eqs. for DMDc with an unknown B, straight from two truncated SVDs:
    Z = [X; U] ~ U_t S_t V_t^T (rank p), X' ~ U_h S_h V_h^T (rank r),
    A~ = U_h^T X' V_t S_t^-1 U_t1^T U_h, B~ = U_h^T X' V_t S_t^-1 U_t2^T.
    Returns the full-space operators U_h A~ U_h^T (n x n) and U_h B~ (n x m), which do not
    depend on the signs of the singular vectors, and the kept singular values."""
    Xp, Xn = X[:, :-1], X[:, 1:]
    n = X.shape[0]
    Ut, St, Vt = np.linalg.svd(np.vstack([Xp, U]), full_matrices=False)
    Ut, St, Vt = Ut[:, :p], St[:p], Vt[:p].T
    Uh, Sh, _ = np.linalg.svd(Xn, full_matrices=False)
    Uh, Sh = Uh[:, :r], Sh[:r]
    core = Uh.T @ Xn @ Vt / St
    A = core @ Ut[:n].T @ Uh
    B = core @ Ut[n:].T
    return Uh @ A @ Uh.T, Uh @ B, St, Sh


def latent_field(n=2000, q=6, m=1, k=300, seed=0):
    """Snapshots X (n, k+1) of q latent states lifted by orthonormal modes Phi (n, q), inputs U (m, k)."""
    rng = np.random.default_rng(seed)
    Ar = rng.normal(size=(q, q))
    Ar *= 0.95 / np.max(np.abs(np.linalg.eigvals(Ar)))
    Br = rng.normal(size=(q, m))
    Phi, _ = np.linalg.qr(rng.normal(size=(n, q)))
    Z = np.zeros((q, k + 1))
    Z[:, 0] = rng.normal(size=q)
    U = rng.normal(size=(m, k))
    for t in range(k):
        Z[:, t + 1] = Ar @ Z[:, t] + Br @ U[:, t] + 0.1 * rng.normal(size=q)
    return Phi, Phi @ Z, U, rng
