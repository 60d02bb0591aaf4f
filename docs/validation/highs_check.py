# Independent feasibility check of the vertical-segment problem with HiGHS
# (no ratbrdf code): back parametrization, Chebyshev tensor basis, no pole
# rows (a relaxation of ratbrdf's problem). The prefactor (6th argument,
# default cos-l-cos-v as ratbrdf's default fits; or none): c P / Q lies in
# [lo, hi] exactly when P / Q lies in [lo / c, hi / c] for c > 0, so the
# segment ends are divided by c = cos tl cos tv.
import sys, math, numpy as np
from scipy.optimize import linprog
f, N, dt = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
rows = [list(map(float, l.split())) for l in open(f) if l.strip() and not l.startswith('#')]
A = np.array(rows); A = A[A[:,1] >= 0]          # retro half in file coordinates
rng = np.random.default_rng(0)
idx = rng.choice(len(A), size=min(int(sys.argv[4]), len(A)), replace=False)
A = A[idx]
tl = A[:,0]; x, y = A[:,1], A[:,2]; val = A[:,3]
tv = np.hypot(x, y); ph = np.arctan2(y, x)
l = np.stack([np.sin(tl), 0*tl, np.cos(tl)], 1)
v = np.stack([np.sin(tv)*np.cos(ph), -np.sin(tv)*np.sin(ph), np.cos(tv)], 1)
vm = v * np.array([-1, -1, 1]); b = vm + l; b /= np.linalg.norm(b, axis=1)[:, None]
tb = np.arccos(np.clip(b[:,2], -1, 1)); pb = np.arctan2(b[:,1], b[:,0])
X = np.stack([tl, tb*np.cos(pb), tb*np.sin(pb)], 1)
U = 2*(X - X.min(0))/(X.max(0) - X.min(0)) - 1
caps = [2, 31, 31]
idxs = []
for tot in range(0, 70):
    for a in range(0, min(tot, caps[0]) + 1):
        for bb in range(0, min(tot - a, caps[1]) + 1):
            c = tot - a - bb
            if c <= caps[2]: idxs.append((a, bb, c))
    if len(idxs) >= N: break
def cheb(u, k): return np.cos(k*np.arccos(np.clip(u, -1, 1)))
B = np.stack([cheb(U[:,0],a)*cheb(U[:,1],bb)*cheb(U[:,2],c) for a,bb,c in idxs[:N]], 1)
lo = np.maximum(val - dt, 0); hi = val + dt
prefactor = sys.argv[6] if len(sys.argv) > 6 else "cos-l-cos-v"
if prefactor == "cos-l-cos-v":
    cfac = np.cos(tl) * np.cos(tv)
    assert (cfac > 0).all(), "every retro-half sample has tl, tv < 90 degrees"
    lo, hi = lo / cfac, hi / cfac
elif prefactor != "none":
    sys.exit(f"prefactor {prefactor}: cos-l-cos-v or none")
w = np.clip((hi - lo)/(np.abs(hi) + np.abs(lo)), 1e-12, 1)
for np_ in [int(s) for s in sys.argv[5].split(',')]:
    nq = N - np_
    up = np.hstack([-B[:, :np_], hi[:,None]*B[:, :nq]]); dn = np.hstack([B[:, :np_], -lo[:,None]*B[:, :nq]])
    R = np.vstack([up, dn]); R /= np.linalg.norm(R, axis=1)[:, None]; W = np.concatenate([w, w])
    # max t  s.t.  R z >= t W  ->  -R z + W t <= 0
    Aub = np.hstack([-R, W[:,None]]); bub = np.zeros(len(R))
    c = np.zeros(N + 1); c[-1] = -1
    res = linprog(c, A_ub=Aub, b_ub=bub, bounds=[(-1,1)]*N + [(None, 1)], method='highs')
    t = -res.fun if res.fun is not None else float("nan")  # no optimum: HiGHS's message says why
    print(f"N={N} np={np_} nq={nq} samples={len(A)} prefactor={prefactor} status={res.status} t*={t:.3e} ({res.message})")
